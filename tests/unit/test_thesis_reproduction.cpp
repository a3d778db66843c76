// Reproductions of the thesis' results (chapter 8) and an oracle: a direct
// transcription of appendix C.5-C.9 (local map shift, clip, Bresenham, update)
// against which the thesis mode of LocalMap must agree cell for cell, and the
// C.9 rotation against which the LocalPipeline in thesis mode must.
#include "helimap/core/local_map.hpp"
#include "helimap/core/pipeline.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

using namespace helimap::core;

namespace oracle {
// ---- appendix C, transcribed (feet; struct fields as in appendix D) ----------
#define SQUARE(a) ((a) * (a))
#define ROUND(a) ((((a)-floor(a)) < 0.5) ? (int)floor(a) : (int)ceil(a))
#define MAX(a, b) (((a) > (b)) ? (a) : (b))
#define ABS(a) (((a) < 0) ? -(a) : (a))
#define ZSGN(a) (((a) < 0) ? -1 : (a) > 0 ? 1 : 0)

struct local_map_ref {
  double x, y, z;
  int x_cells, y_cells, z_cells;
  float cell_size;
  float x_desired_offset, y_desired_offset, z_desired_offset;
  float max_deviation;
  float x_offset, y_offset, z_offset;
  int hit_points, miss_points;
  std::vector<int> cells;
};

int* get_local_map_cell(local_map_ref* map, int x, int y, int z) {
  // the thesis does no bounds check; the oracle must not write out of bounds
  if (x < 0 || y < 0 || z < 0 || x >= map->x_cells || y >= map->y_cells || z >= map->z_cells) return nullptr;
  return &map->cells[x * map->y_cells * map->z_cells + y * map->z_cells + z];
}
void mark_open_cell(local_map_ref* map, int x, int y, int z) {
  if (int* c = get_local_map_cell(map, x, y, z)) *c = *c + map->miss_points;
}
void mark_hit_cell(local_map_ref* map, int x, int y, int z) {
  if (int* c = get_local_map_cell(map, x, y, z)) *c = *c + map->hit_points;
}

void init_local_map(double heli_x, double heli_y, double heli_z, local_map_ref* map) {
  map->cells.assign(map->x_cells * map->y_cells * map->z_cells, 0);
  map->x_offset = map->x_desired_offset;
  map->y_offset = map->y_desired_offset;
  map->z_offset = map->z_desired_offset;
  map->x = heli_x - map->x_offset;
  map->y = heli_y - map->y_offset;
  map->z = heli_z - map->z_offset;
}

void move_local_map(double heli_x, double heli_y, double heli_z, local_map_ref* map) {
  int x_cells = map->x_cells, y_cells = map->y_cells, z_cells = map->z_cells;
  float cell_size = map->cell_size;
  double newX = heli_x, newY = heli_y, newZ = heli_z;  // sensor offset 0
  double desiredX = map->x + map->x_desired_offset;
  double desiredY = map->y + map->y_desired_offset;
  double desiredZ = map->z + map->z_desired_offset;
  double deltaX = newX - desiredX, deltaY = newY - desiredY, deltaZ = newZ - desiredZ;
  if ((sqrt(SQUARE(deltaX) + SQUARE(deltaY) + SQUARE(deltaZ))) < ((double)map->max_deviation)) {
    map->x_offset = newX - map->x;
    map->y_offset = newY - map->y;
    map->z_offset = newZ - map->z;
    return;
  }
  int cell_deltaX = (int)ROUND(deltaX / cell_size);
  int cell_deltaY = (int)ROUND(deltaY / cell_size);
  int cell_deltaZ = (int)ROUND(deltaZ / cell_size);
  map->x += cell_deltaX * cell_size;
  map->y += cell_deltaY * cell_size;
  map->z += cell_deltaZ * cell_size;
  map->x_offset = newX - map->x;
  map->y_offset = newY - map->y;
  map->z_offset = newZ - map->z;
  std::vector<int> temp(map->cells.size(), 0);
  int x = -cell_deltaX;
  for (int i = 0; i < x_cells; i++) {
    int y = -cell_deltaY;
    for (int j = 0; j < y_cells; j++) {
      int z = -cell_deltaZ;
      for (int k = 0; k < z_cells; k++) {
        if ((x >= 0) && (x < x_cells) && (y >= 0) && (y < y_cells) && (z >= 0) && (z < z_cells))
          temp[x * y_cells * z_cells + y * z_cells + z] = map->cells[i * y_cells * z_cells + j * z_cells + k];
        z++;
      }
      y++;
    }
    x++;
  }
  map->cells = temp;
}

void map_clip_line3d(local_map_ref* map, double* x_orig, double* y_orig, double* z_orig, double beam_vector[3],
                     int* clip) {
  double x = *x_orig, y = *y_orig, z = *z_orig;
  if (x < 0) {
    y += (0 - x) * beam_vector[1] / beam_vector[0];
    z += (0 - x) * beam_vector[2] / beam_vector[0];
    x = 0;
    *clip = 1;
  } else if (x >= map->x_cells) {
    y += (map->x_cells - x) * beam_vector[1] / beam_vector[0];
    z += (map->x_cells - x) * beam_vector[2] / beam_vector[0];
    x = map->x_cells - 1;
    *clip = 1;
  }
  if (y < 0) {
    x += (0 - y) * beam_vector[0] / beam_vector[1];
    z += (0 - y) * beam_vector[2] / beam_vector[1];
    y = 0;
    *clip = 1;
  } else if (y >= map->y_cells) {
    x += (map->y_cells - y) * beam_vector[0] / beam_vector[1];
    z += (map->y_cells - y) * beam_vector[2] / beam_vector[1];
    y = map->y_cells - 1;
    *clip = 1;
  }
  if (z < 0) {
    x += (0 - z) * beam_vector[0] / beam_vector[2];
    y += (0 - z) * beam_vector[1] / beam_vector[2];
    z = 0;
    *clip = 1;
  } else if (z >= map->z_cells) {
    x += (map->z_cells - z) * beam_vector[0] / beam_vector[2];
    y += (map->z_cells - z) * beam_vector[1] / beam_vector[2];
    z = map->z_cells - 1;
    *clip = 1;
  }
  *x_orig = x;
  *y_orig = y;
  *z_orig = z;
}

void map_mark_line3d(local_map_ref* map, int x1, int y1, int z1, int x2, int y2, int z2) {
  int xd, yd, zd, x, y, z, ax, ay, az, sx, sy, sz, dx, dy, dz;
  dx = x2 - x1;
  dy = y2 - y1;
  dz = z2 - z1;
  ax = ABS(dx) << 1;
  ay = ABS(dy) << 1;
  az = ABS(dz) << 1;
  sx = ZSGN(dx);
  sy = ZSGN(dy);
  sz = ZSGN(dz);
  x = x1;
  y = y1;
  z = z1;
  if (ax >= MAX(ay, az)) {
    yd = ay - (ax >> 1);
    zd = az - (ax >> 1);
    for (;;) {
      if (x == x2) return;
      mark_open_cell(map, x, y, z);
      if (yd >= 0) {
        y += sy;
        yd -= ax;
      }
      if (zd >= 0) {
        z += sz;
        zd -= ax;
      }
      x += sx;
      yd += ay;
      zd += az;
    }
  } else if (ay >= MAX(ax, az)) {
    xd = ax - (ay >> 1);
    zd = az - (ay >> 1);
    for (;;) {
      if (y == y2) return;
      mark_open_cell(map, x, y, z);
      if (xd >= 0) {
        x += sx;
        xd -= ay;
      }
      if (zd >= 0) {
        z += sz;
        zd -= ay;
      }
      y += sy;
      xd += ax;
      zd += az;
    }
  } else if (az >= MAX(ax, ay)) {
    xd = ax - (az >> 1);
    yd = ay - (az >> 1);
    for (;;) {
      if (z == z2) return;
      mark_open_cell(map, x, y, z);
      if (xd >= 0) {
        x += sx;
        xd -= az;
      }
      if (yd >= 0) {
        y += sy;
        yd -= az;
      }
      z += sz;
      xd += ax;
      yd += ay;
    }
  }
}

struct Ray {
  double beam[3];
  float range;
};

void update_local_map(double hx, double hy, double hz, const std::vector<Ray>& rays, float maxRange,
                      local_map_ref* map) {
  float cell_size = map->cell_size;
  int heliX = ROUND((map->x_offset - 0.5) / cell_size);
  int heliY = ROUND((map->y_offset - 0.5) / cell_size);
  int heliZ = ROUND((map->z_offset - 0.5) / cell_size);
  move_local_map(hx, hy, hz, map);
  for (const Ray& r : rays) {
    double beam_vector[3] = {r.beam[0], r.beam[1], r.beam[2]};
    float range = r.range;
    int clip = 0;
    if (range >= maxRange) {
      clip = 1;
      range = maxRange;
    }
    double x = (map->x_offset + range * beam_vector[0]) / cell_size;
    double y = (map->y_offset + range * beam_vector[1]) / cell_size;
    double z = (map->z_offset + range * beam_vector[2]) / cell_size;
    map_clip_line3d(map, &x, &y, &z, beam_vector, &clip);
    int x_int = (int)ROUND(x - 0.5), y_int = (int)ROUND(y - 0.5), z_int = (int)ROUND(z - 0.5);
    map_mark_line3d(map, heliX, heliY, heliZ, x_int, y_int, z_int);
    if (!clip)
      mark_hit_cell(map, x_int, y_int, z_int);
    else
      mark_open_cell(map, x_int, y_int, z_int);
  }
}
// C.9's orientation: the helicopter's x axis turned by the sensor's angles,
// then by each sample's angle about the world z; the sensor placed at the
// helicopter plus its offset turned by the helicopter (C.5).
// set_rotation_matrix is not printed in appendix C; the oracle takes the
// aerospace 3-2-1 convention of the navigation system (yaw psi about z, then
// pitch theta about y, then roll phi about x; body -> NED), which is also what
// helimap's rotationFromRpy is.
void set_rotation_matrix(double m[3][3], double phi, double theta, double psi) {
  const double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta), cp = cos(psi), sp = sin(psi);
  m[0][0] = ct * cp;
  m[0][1] = sf * st * cp - cf * sp;
  m[0][2] = cf * st * cp + sf * sp;
  m[1][0] = ct * sp;
  m[1][1] = sf * st * sp + cf * cp;
  m[1][2] = cf * st * sp - sf * cp;
  m[2][0] = -st;
  m[2][1] = sf * ct;
  m[2][2] = cf * ct;
}
void matrix_times_vector(double m[3][3], const double v[3], double out[3]) {
  for (int r = 0; r < 3; ++r) out[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
}

struct mapperIn_ref {
  double heli_x, heli_y, heli_z;
  double heli_phi, heli_theta, heli_psi;
  double sensor_x, sensor_y, sensor_z;
  double sensor_phi, sensor_theta, sensor_psi;
  std::vector<double> angles;
  std::vector<float> ranges;
  float maxRange;
};

void update_local_map_c9(const mapperIn_ref* in, local_map_ref* map) {
  double heli_orient[3][3], sensor_orient[3][3], beam_orient[3][3];
  double orig_vector[3] = {1.0, 0.0, 0.0};
  double heli_vector[3], sensor_vector[3], beam_vector[3];
  set_rotation_matrix(heli_orient, in->heli_phi, in->heli_theta, in->heli_psi);
  matrix_times_vector(heli_orient, orig_vector, heli_vector);
  set_rotation_matrix(sensor_orient, in->sensor_phi, in->sensor_theta, in->sensor_psi);
  matrix_times_vector(sensor_orient, heli_vector, sensor_vector);
  // C.5: the sensor's offset in the helicopter frame, turned into the global frame
  double sensor_heli_offset[3] = {in->sensor_x, in->sensor_y, in->sensor_z}, sensor_global_offset[3];
  matrix_times_vector(heli_orient, sensor_heli_offset, sensor_global_offset);
  std::vector<Ray> rays;
  for (size_t i = 0; i < in->angles.size(); i++) {
    set_rotation_matrix(beam_orient, 0.0f, 0.0f, in->angles[i]);
    matrix_times_vector(beam_orient, sensor_vector, beam_vector);
    rays.push_back({{beam_vector[0], beam_vector[1], beam_vector[2]}, in->ranges[i]});
  }
  update_local_map(in->heli_x + sensor_global_offset[0], in->heli_y + sensor_global_offset[1],
                   in->heli_z + sensor_global_offset[2], rays, in->maxRange, map);
}
#undef SQUARE
#undef ROUND
#undef MAX
#undef ABS
#undef ZSGN
}  // namespace oracle

namespace {
constexpr double kFt = 1.0;  // the oracle and the thesis config run in feet here

LocalMapOptions thesisOptionsFeet() {
  LocalMapOptions o;
  o.dims = {30, 30, 3};
  o.cell_size_m = 4.0 * kFt;
  o.desired_offset_m = Vec3(58, 58, 6);
  o.max_deviation_m = 6;
  o.traversal = Traversal::kBresenham;
  o.rule = UpdateRule::kThesis;
  o.hit_points = 3;
  o.miss_points = -1;
  o.lattice_aligned = false;
  o.thesis_compat = true;
  return o;
}

oracle::local_map_ref thesisOracleFeet() {
  oracle::local_map_ref ref{};
  ref.x_cells = 30;
  ref.y_cells = 30;
  ref.z_cells = 3;
  ref.cell_size = 4;
  ref.x_desired_offset = 58;
  ref.y_desired_offset = 58;
  ref.z_desired_offset = 6;
  ref.max_deviation = 6;
  ref.hit_points = 3;
  ref.miss_points = -1;
  return ref;
}
}  // namespace

TEST_CASE("thesis mode equals a direct transcription of appendix C on a fixed ray set", "[unit][thesis]") {
  const LocalMapOptions o = thesisOptionsFeet();
  LocalMap mine(o);
  oracle::local_map_ref ref = thesisOracleFeet();

  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(-1, 1);
  const float max_range = 65.0f;
  SensorLimits lim;
  lim.min_range_m = 0;
  lim.max_range_m = max_range;
  lim.min_azimuth_rad = -10;
  lim.max_azimuth_rad = 10;
  Vec3 heli(1000.0, -400.0, -30.0);
  oracle::init_local_map(heli.x(), heli.y(), heli.z(), &ref);
  mine.follow(heli);
  int moves = 0;
  for (int update = 0; update < 200; ++update) {
    // fly north-east at ~1.5 ft per update with small vertical wobble
    heli += Vec3(1.25, 0.75, 0.25 * std::round(2 * u(rng)));
    std::vector<oracle::Ray> rays;
    std::vector<SensorSample> samples;
    for (int i = 0; i < 25; ++i) {
      const double yaw = 1.4 * u(rng), pitch = 0.05 * u(rng);
      Vec3 dir(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch));
      dir.normalize();
      const float range = static_cast<float>(0.25 * std::round(4 * (40 + 36 * u(rng))));  // 4..76 ft, some misses
      rays.push_back({{dir.x(), dir.y(), dir.z()}, range});
      SensorSample s;
      s.sensor_pose.position = heli;
      s.sensor_pose.orientation = Quat::FromTwoVectors(Vec3::UnitX(), dir);
      s.range_m = range;
      samples.push_back(s);
    }
    oracle::update_local_map(heli.x(), heli.y(), heli.z(), rays, max_range, &ref);
    moves += mine.follow(heli) ? 1 : 0;
    mine.integrate(samples, lim);
    // positions agree
    REQUIRE(mine.origin().x() == Approx(ref.x));
    REQUIRE(mine.origin().y() == Approx(ref.y));
    REQUIRE(mine.origin().z() == Approx(ref.z));
  }
  CHECK(moves > 20);  // the ray set exercises the shift, not just the marking
  int differ = 0, nonzero = 0;
  for (int x = 0; x < 30; ++x)
    for (int y = 0; y < 30; ++y)
      for (int z = 0; z < 3; ++z) {
        const int r = ref.cells[x * 90 + y * 3 + z];
        nonzero += r != 0;
        if (mine.at({x, y, z}) != r) ++differ;
      }
  CHECK(nonzero > 300);
  CHECK(differ == 0);
}

namespace {
// Figure 8-2/8-3: many samples of a static object at 30 ft along one line.
std::vector<double> lineProfile(double sigma_ft, int samples, uint64_t seed) {
  LocalMapOptions o;
  o.dims = {80, 1, 1};
  o.cell_size_m = 1.0;  // 1 ft cells, so cell k spans [k, k+1) ft
  o.desired_offset_m = Vec3(0.5, 0.5, 0.5);
  o.max_deviation_m = 100;
  o.traversal = Traversal::kBresenham;
  o.rule = UpdateRule::kThesis;
  o.hit_points = 10;
  o.miss_points = -1;
  o.lattice_aligned = false;
  LocalMap m(o);
  const Vec3 sensor(0.5, 0.5, 0.5);
  m.follow(sensor);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> err(0.0, sigma_ft);
  SensorLimits lim;
  lim.min_range_m = 0.0;
  lim.max_range_m = 79;
  std::vector<SensorSample> batch;
  for (int i = 0; i < samples; ++i) {
    SensorSample s;
    s.sensor_pose.position = sensor;
    s.range_m = std::max(0.0, 30.0 - 0.5 + err(rng));  // the wall's face at 30 ft
    batch.push_back(s);
  }
  m.integrate(batch, lim);
  std::vector<double> v(80);
  for (int k = 0; k < 80; ++k) v[k] = double(m.at({k, 0, 0})) / samples;
  return v;
}
}  // namespace

TEST_CASE("Figure 8-2: sigma 3 ft, +10/-1 -> free up to about 27 ft, occupied near 30 ft, ~0 beyond 35 ft",
          "[unit][thesis]") {
  const auto v = lineProfile(3.0, 20000, 82);
  for (int k = 0; k < 27; ++k) CHECK(v[k] < 0);
  double peak = 0;
  int peak_at = 0;
  for (int k = 0; k < 80; ++k)
    if (v[k] > peak) {
      peak = v[k];
      peak_at = k;
    }
  CHECK(std::abs(peak_at - 29) <= 2);  // the face at 29.5 ft (cell 29)
  CHECK(peak > 0.8);                   // ~10 * 0.13 - P(further) per sample
  for (int k = 36; k < 80; ++k) CHECK(std::abs(v[k]) < 0.15 * peak);
  for (int k = 42; k < 80; ++k) CHECK(std::abs(v[k]) < 0.01);
}

TEST_CASE("Figure 8-3: with sigma 10 ft the wall is still marked", "[unit][thesis]") {
  const auto v = lineProfile(10.0, 40000, 83);
  // free space well in front of the wall, and the free/occupied boundary near it
  for (int k = 0; k < 15; ++k) CHECK(v[k] < 0);
  int first_positive = -1;
  for (int k = 0; k < 80; ++k)
    if (v[k] > 0) {
      first_positive = k;
      break;
    }
  CHECK(first_positive >= 25);
  CHECK(first_positive <= 35);
  double occupied_mass = 0;
  for (int k = 25; k < 50; ++k) occupied_mass += std::max(0.0, v[k]);
  CHECK(occupied_mass > 0.5);
}

namespace {

// The C.9 oracle and the LocalPipeline (the code the local mapper runs) on the same
// flight: attitude, mount and angles as a nav state and a laser would give them.
struct RotationRun {
  int differ = 0, nonzero = 0, moves = 0;
};

RotationRun runRotation(BeamRotation rotation, double roll_pitch_scale, double mount_scale) {
  LocalStageOptions so;
  so.local_map = thesisOptionsFeet();
  so.beam_rotation = rotation;
  so.pose_uncertainty = PoseUncertainty::kIgnore;
  so.update_rate = 1000000;
  LocalPipeline pipe(so);
  oracle::local_map_ref ref = thesisOracleFeet();
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1, 1);
  oracle::mapperIn_ref in{};
  in.heli_x = 1000;
  in.heli_y = -400;
  in.heli_z = -30;
  in.sensor_x = 1.5 * mount_scale;  // ft, body frame
  in.sensor_y = 0.3 * mount_scale;
  in.sensor_z = 2.0 * mount_scale;
  in.sensor_phi = 0.05 * mount_scale;
  in.sensor_theta = -0.08 * mount_scale;  // tilted down a little
  in.sensor_psi = 0.03 * mount_scale;
  in.maxRange = 65;
  Pose mount;
  mount.position = Vec3(in.sensor_x, in.sensor_y, in.sensor_z);
  mount.orientation = Quat(rotationFromRpy(in.sensor_phi, in.sensor_theta, in.sensor_psi));
  SensorLimits lim;
  lim.min_range_m = 0;
  lim.max_range_m = in.maxRange;
  lim.min_azimuth_rad = -10;
  lim.max_azimuth_rad = 10;
  RotationRun r;
  bool first = true;
  for (int update = 0; update < 200; ++update) {
    in.heli_x += 1.25;
    in.heli_y += 0.75;
    in.heli_z += 0.25 * std::round(2 * u(rng));
    in.heli_phi = 0.15 * roll_pitch_scale * u(rng);
    in.heli_theta = 0.12 * roll_pitch_scale * u(rng);
    in.heli_psi = 0.4 + 0.3 * u(rng);
    in.angles.clear();
    in.ranges.clear();
    const int64_t t = int64_t(update + 1) * 50'000'000;
    StampedPose p;
    p.stamp_ns = t;
    p.pose.position = Vec3(in.heli_x, in.heli_y, in.heli_z);
    p.pose.orientation = Quat(rotationFromRpy(in.heli_phi, in.heli_theta, in.heli_psi));
    REQUIRE(pipe.pushPose(p));
    std::vector<TimedSample> samples;
    for (int i = 0; i < 25; ++i) {  // one update's 25 samples across the sweep
      const double a = 1.4 * u(rng);
      const float range = static_cast<float>(0.25 * std::round(4 * (40 + 36 * u(rng))));
      in.angles.push_back(a);
      in.ranges.push_back(range);
      TimedSample s;
      s.stamp_ns = t;
      s.azimuth_rad = a;
      s.range_m = range;
      samples.push_back(s);
    }
    if (first) {
      // C.3: the map is first placed at the sensor
      double h[3][3], off[3] = {in.sensor_x, in.sensor_y, in.sensor_z}, g[3];
      oracle::set_rotation_matrix(h, in.heli_phi, in.heli_theta, in.heli_psi);
      oracle::matrix_times_vector(h, off, g);
      oracle::init_local_map(in.heli_x + g[0], in.heli_y + g[1], in.heli_z + g[2], &ref);
      first = false;
    }
    oracle::update_local_map_c9(&in, &ref);
    const uint64_t moves0 = pipe.map().stats().moves;
    pipe.integrate(samples, mount, lim, {}, {});
    r.moves += pipe.map().stats().moves > moves0 ? 1 : 0;
    REQUIRE(pipe.map().origin().x() == Approx(ref.x));
    REQUIRE(pipe.map().origin().y() == Approx(ref.y));
    REQUIRE(pipe.map().origin().z() == Approx(ref.z));
  }
  for (int x = 0; x < 30; ++x)
    for (int y = 0; y < 30; ++y)
      for (int z = 0; z < 3; ++z) {
        const int v = ref.cells[x * 90 + y * 3 + z];
        r.nonzero += v != 0;
        if (pipe.map().at({x, y, z}) != v) ++r.differ;
      }
  return r;
}
}  // namespace

TEST_CASE("C.9 rotation: the pipeline in thesis mode equals the oracle with roll, pitch and a tilted offset mount",
          "[unit][thesis]") {
  const RotationRun thesis = runRotation(BeamRotation::kThesis, 1, 1);
  INFO("thesis: " << thesis.nonzero << " known cells, " << thesis.differ << " differ, " << thesis.moves << " moves");
  CHECK(thesis.moves > 20);
  CHECK(thesis.nonzero > 300);
  CHECK(thesis.differ == 0);
  // helimap's order (beam in the sensor frame, then mount, then body) differs where roll and pitch are not zero...
  const RotationRun body = runRotation(BeamRotation::kBody, 1, 1);
  INFO("body: " << body.differ << " differ");
  CHECK(body.differ > 30);
  // ... and agrees with the thesis' where the only rotations are yaws (they commute)
  const RotationRun level = runRotation(BeamRotation::kBody, 0, 0);
  CHECK(level.nonzero > 300);
  CHECK(level.differ == 0);
}
