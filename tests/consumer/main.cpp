// Maps a wall 10 m north with helimap's pipeline and asks the map about it.
#include <helimap/core/pipeline.hpp>

#include <cstdio>

int main() {
  using namespace helimap::core;
  LocalStageOptions local;
  GlobalStageOptions global;
  global.tree.initial_box = {Vec3(-64, -64, -16), Vec3(64, 64, 16)};
  VehicleMapper mapper(local, global);
  for (int batch = 0; batch < 8; ++batch) {
    std::vector<WorldRay> rays;
    for (int i = -20; i <= 20; ++i) rays.push_back({Vec3(0, 0, -3), Vec3(10.2, 0.25 * i, -3), true});
    mapper.integrateRays(rays, Vec3(0, 0, -3));
  }
  mapper.finish();
  const auto hit = mapper.tree().raycast(Vec3(0, 0, -3), Vec3(1, 0, 0), 30);
  if (!hit) return 1;
  std::printf("wall at %.2f m, %zu leaves\n", hit->distance_m, mapper.tree().leafCount());
  return hit->distance_m > 9.5 && hit->distance_m < 10.5 ? 0 : 1;
}
