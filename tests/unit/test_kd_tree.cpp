// Global map kd-tree (thesis chapter 7, appendix C.10-C.16).
#include "helimap/core/kd_tree.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace helimap::core;

namespace {
KdTreeOptions opts(Box root, double min_cell, int32_t tol = 0) {
  KdTreeOptions o;
  o.initial_box = root;
  o.min_cell_size_m = min_cell;
  o.merge_tolerance = tol;
  return o;
}
Box box(double x0, double y0, double z0, double x1, double y1, double z1) {
  return {Vec3(x0, y0, z0), Vec3(x1, y1, z1)};
}
}  // namespace

TEST_CASE("Figure 7-2: subdivision along the longest axis, child 0 on the negative side", "[unit][kd_tree][thesis]") {
  KdTree t(opts(box(0, 0, 0, 60, 80, 10), 5));
  REQUIRE(t.addBox(box(0, 0, 0, 5, 5, 5), 7));
  // walk from the root to the leaf holding the box, recording split axes
  std::vector<int> axes;
  Box b = t.rootBox();
  auto s = t.snapshot();  // pre-order: root, child0 subtree first
  size_t i = 0;
  while (s.preorder[i].first != KdTree::kLeaf) {
    const int a = s.preorder[i].first;
    axes.push_back(a);
    // the split is along the longest axis of the node (ties as in C.13)
    const Vec3 sz = b.size();
    CHECK(sz[a] == sz.maxCoeff());
    b.hi[a] = 0.5 * (b.lo[a] + b.hi[a]);  // child 0: negative side holds the box at the origin
    ++i;
  }
  REQUIRE(axes.size() >= 2);
  CHECK(axes[0] == 1);  // top level split along y, creating cell A
  CHECK(axes[1] == 0);  // A split along x, creating B
  const auto leaf = t.leafAt(Vec3(2, 2, 2));
  REQUIRE(leaf);
  CHECK(leaf->value == 7);
  CHECK(leaf->box.size().maxCoeff() < 10.0);  // about the box's size (>= min, < 2 min)
  CHECK(leaf->box.size().minCoeff() >= 5.0);
  CHECK(t.leafAt(Vec3(50, 70, 5))->value == 0);
}

TEST_CASE("conglomeration merges 15 and 17 at tolerance 3 and not at tolerance 1", "[unit][kd_tree][thesis]") {
  for (int32_t tol : {3, 1}) {
    KdTree t(opts(box(0, 0, 0, 20, 10, 10), 5, tol));
    t.addBox(box(0, 0, 0, 10, 10, 10), 15);
    t.addBox(box(10, 0, 0, 20, 10, 10), 17);
    REQUIRE(t.leafCount() == 2);
    const size_t merges = t.conglomerate();
    if (tol == 3) {
      CHECK(merges == 1);
      CHECK(t.leafCount() == 1);
      CHECK(t.leafAt(Vec3(1, 1, 1))->value == 16);  // (15 + 17) / 2
    } else {
      CHECK(merges == 0);
      CHECK(t.leafCount() == 2);
    }
  }
}

TEST_CASE("thesis add mode sums occupancy, set mode replaces it, descendants are all marked", "[unit][kd_tree]") {
  KdTreeOptions o = opts(box(0, 0, 0, 40, 40, 40), 5);
  o.add_mode = AddMode::kAdd;
  KdTree t(o);
  t.addBox(box(0, 0, 0, 5, 5, 5), 3);
  t.addBox(box(0, 0, 0, 5, 5, 5), 3);
  CHECK(t.leafAt(Vec3(1, 1, 1))->value == 6);
  // a big box covering split cells marks every descendant leaf
  t.addBox(box(0, 0, 0, 20, 40, 40), -1);
  CHECK(t.leafAt(Vec3(1, 1, 1))->value == 5);
  CHECK(t.leafAt(Vec3(15, 30, 30))->value == -1);
  CHECK(t.leafAt(Vec3(30, 30, 30))->value == 0);
  t.addBox(box(0, 0, 0, 5, 5, 5), 100, AddMode::kSet);
  CHECK(t.leafAt(Vec3(1, 1, 1))->value == 100);
}

TEST_CASE("the same-size rule with the cube-root-of-one-half tolerance", "[unit][kd_tree][thesis]") {
  // min cell 5: rounddown = 5 * (1 - 0.7937) = 1.03. A 4 x 4 x 4 box inside a
  // 5-ish leaf marks that leaf; a box spanning a split plane by < rounddown
  // does not split the incoming box.
  KdTree t(opts(box(0, 0, 0, 40, 40, 40), 5));
  t.addBox(box(0.5, 0.5, 0.5, 4.5, 4.5, 4.5), 9);
  const auto l = t.leafAt(Vec3(0.1, 0.1, 0.1));
  REQUIRE(l);
  CHECK(l->value == 9);
  CHECK(l->box.size().maxCoeff() == Approx(5.0));
  // 0.5 m beyond the plane x = 5 stays in child 0
  const size_t before = t.leafCount();
  t.addBox(box(0.5, 0.5, 0.5, 5.5, 4.5, 4.5), 9);
  CHECK(t.leafAt(Vec3(6, 1, 1))->value == 0);
  CHECK(t.leafCount() == before);
}

TEST_CASE("incremental conglomeration gives the same tree as the full pass, visiting less", "[unit][kd_tree]") {
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<int> cell(0, 63), val(-3, 3);
  KdTreeOptions o = opts(box(0, 0, 0, 64, 64, 8), 1, 1);
  KdTree inc(o), full(o);
  for (int round = 0; round < 30; ++round) {
    for (int i = 0; i < 50; ++i) {
      const double x = cell(rng), y = cell(rng), z = cell(rng) % 8;
      const int v = val(rng);
      inc.addBox(box(x, y, z, x + 1, y + 1, z + 1), v);
      full.addBox(box(x, y, z, x + 1, y + 1, z + 1), v);
    }
    inc.conglomerate();
    full.conglomerateFull();
  }
  CHECK(inc.sameFunction(full));
  CHECK(inc.leafCount() == full.leafCount());
}

TEST_CASE("parents keep the mean or the max of their children: a coarse view at any cell size", "[unit][kd_tree]") {
  for (ParentValue pv : {ParentValue::kMean, ParentValue::kMax}) {
    KdTreeOptions o = opts(box(0, 0, 0, 16, 16, 16), 1);
    o.parent_value = pv;
    KdTree t(o);
    t.addBox(box(0, 0, 0, 1, 1, 1), 800);
    double n_coarse = 0, max_coarse = -1e9;
    t.forEachCoarse(9.0, [&](const Leaf& l) {
      ++n_coarse;
      max_coarse = std::max<double>(max_coarse, l.value);
      CHECK(l.box.size().maxCoeff() >= 8.0);
    });
    CHECK(n_coarse >= 2);
    if (pv == ParentValue::kMax)
      CHECK(max_coarse == 800);
    else
      CHECK(max_coarse == (800 >> 9));  // nine halvings (integer means) from the 1 m leaf to the 8 m node
  }
}

TEST_CASE("flat_z splitting keeps cells thin in z for planar scans", "[unit][kd_tree]") {
  // a horizontal slab of free space one metre thick, as a planar scan leaves it
  auto run = [](SplitPolicy p) {
    KdTreeOptions o = opts(box(-64, -64, -16, 64, 64, 16), 1);
    o.split_policy = p;
    KdTree t(o);
    for (int x = -40; x < 40; x += 2)
      for (int y = -40; y < 40; y += 2) t.addBox(box(x, y, -1, x + 2, y + 2, 0), -400);
    t.conglomerate();
    return t.leafCount();
  };
  const size_t longest = run(SplitPolicy::kLongestAxis), flat = run(SplitPolicy::kFlatZ);
  INFO("leaves: longest axis " << longest << ", flat z " << flat);
  CHECK(flat < longest);
}

TEST_CASE("the root grows for data outside it, trees share one lattice whatever came first", "[unit][kd_tree]") {
  KdTreeOptions o = opts(box(-10, -10, -10, 10, 10, 10), 1);
  KdTree a(o), b(o);
  a.addBox(box(100, 0, 0, 101, 1, 1), 5);
  a.addBox(box(-300, 0, 0, -299, 1, 1), 6);
  b.addBox(box(-300, 0, 0, -299, 1, 1), 6);
  b.addBox(box(100, 0, 0, 101, 1, 1), 5);
  CHECK(a.leafAt(Vec3(100.5, 0.5, 0.5))->value == 5);
  CHECK(a.leafAt(Vec3(-299.5, 0.5, 0.5))->value == 6);
  CHECK(a.sameFunction(b));
  CHECK(a.rootBox().contains(Vec3(100.5, 0.5, 0.5)));
  // not silently clipped: too far is rejected and counted
  CHECK_FALSE(a.addBox(box(1e8, 0, 0, 1e8 + 1, 1, 1), 1));
  CHECK_FALSE(a.addBox(box(0, 0, 0, std::nan(""), 1, 1), 1));
  CHECK(a.rejectedBoxes() == 2);
  KdTreeOptions fixed = o;
  fixed.grow = false;
  KdTree c(fixed);
  CHECK_FALSE(c.addBox(box(100, 0, 0, 101, 1, 1), 5));
}

TEST_CASE("queries: leaf at a point, stats over a box, ray to the first obstacle, clearance, changes since v",
          "[unit][kd_tree]") {
  KdTree t(opts(box(0, 0, 0, 64, 64, 16), 1));
  t.addBox(box(0, 0, 0, 64, 64, 16), -400);   // known free
  t.addBox(box(30, 10, 4, 32, 20, 8), 2000);  // a wall
  const uint32_t v = t.version();
  t.addBox(box(50, 50, 0, 51, 51, 1), 900);
  const auto l = t.leafAt(Vec3(31, 15, 5));
  REQUIRE(l);
  CHECK(l->value == 2000);
  const auto st = t.statsInBox(box(28, 10, 4, 32, 20, 8));
  REQUIRE(st);
  CHECK(st->min == -400);
  CHECK(st->max == 2000);
  CHECK(st->mean == Approx(0.5 * 2000 + 0.5 * -400));
  const auto hit = t.raycast(Vec3(1, 15, 5), Vec3(1, 0, 0), 100);
  REQUIRE(hit);
  CHECK(hit->distance_m == Approx(29.0));
  CHECK(hit->leaf.value == 2000);
  CHECK_FALSE(t.raycast(Vec3(1, 40, 5), Vec3(1, 0, 0), 100));
  CHECK_FALSE(t.raycast(Vec3(1, 15, 5), Vec3(1, 0, 0), 20));
  const auto c = t.clearance(Vec3(25, 15, 5), 20);
  REQUIRE(c);
  CHECK(*c == Approx(5.0));
  CHECK_FALSE(t.clearance(Vec3(5, 60, 12), 3));
  size_t changed = 0;
  t.changedSince(v, [&](const Leaf& x) {
    ++changed;
    CHECK(x.box.intersects(box(50, 50, 0, 51, 51, 1)));
  });
  CHECK(changed >= 1);
  size_t in_box = 0;
  t.leavesInBox(box(29, 9, 3, 33, 21, 9), [&](const Leaf&) { ++in_box; });
  CHECK(in_box >= 3);
}

TEST_CASE("nodes are 16 bytes in an index pool, freed pairs are reused", "[unit][kd_tree]") {
  STATIC_REQUIRE(sizeof(KdTree::Node) == 16);
  KdTree t(opts(box(0, 0, 0, 64, 64, 64), 1));
  t.addBox(box(0, 0, 0, 1, 1, 1), 5);
  const size_t nodes = t.nodeCount();
  t.addBox(box(0, 0, 0, 1, 1, 1), 0);  // back to the surroundings' value
  CHECK(t.conglomerate() > 0);
  CHECK(t.nodeCount() == 1);
  t.addBox(box(0, 0, 0, 1, 1, 1), 5);
  CHECK(t.nodeCount() == nodes);
  // the pool grows in chunks: never more than one chunk of slack
  CHECK(t.memoryBytes() <= KdTree::NodePool::kChunk * sizeof(KdTree::Node) + 1024);
  for (int i = 0; i < 5000; ++i) t.addBox(box(i % 64, (i / 64) % 64, 0, i % 64 + 1, (i / 64) % 64 + 1, 1), i % 7);
  CHECK(t.memoryBytes() <=
        t.nodeCount() * sizeof(KdTree::Node) + 2 * KdTree::NodePool::kChunk * sizeof(KdTree::Node) + 4096);
}

TEST_CASE("compaction drops freed pairs and keeps the map, its versions and its changes", "[unit][kd_tree]") {
  KdTreeOptions o;
  o.initial_box = {Vec3(0, 0, 0), Vec3(32, 32, 8)};
  o.min_cell_size_m = 1;
  KdTree t(o), ref(o);
  std::mt19937 rng(8);
  for (int i = 0; i < 3000; ++i) {
    const double x = rng() % 32, y = rng() % 32, z = rng() % 8;
    const int v = (i % 3) ? -400 : 900;
    t.addBox({Vec3(x, y, z), Vec3(x + 1, y + 1, z + 1)}, v);
    ref.addBox({Vec3(x, y, z), Vec3(x + 1, y + 1, z + 1)}, v);
  }
  t.addBox({Vec3(0, 0, 0), Vec3(32, 32, 8)}, -400);  // most of it merges away
  ref.addBox({Vec3(0, 0, 0), Vec3(32, 32, 8)}, -400);
  const size_t before = t.memoryBytes();
  t.conglomerate();
  ref.conglomerate();
  const uint32_t v = t.version();
  t.addBox({Vec3(3, 3, 3), Vec3(4, 4, 4)}, 1234);
  ref.addBox({Vec3(3, 3, 3), Vec3(4, 4, 4)}, 1234);
  t.compact();
  CHECK(t.memoryBytes() < before);
  CHECK(t.sameFunction(ref));
  size_t changed = 0;
  t.changedSince(v, [&](const Leaf& l) {
    ++changed;
    CHECK(l.box.contains(Vec3(3.5, 3.5, 3.5)));
  });
  CHECK(changed == 1);
  // still usable after compaction
  t.addBox({Vec3(10, 10, 2), Vec3(11, 11, 3)}, 77);
  CHECK(t.leafAt(Vec3(10.5, 10.5, 2.5))->value == 77);
}

TEST_CASE("addBoxes in one descent builds the tree that addBox one box at a time builds", "[unit][kd_tree]") {
  // the review's two cases: a root grown within the span (the thesis' x1-only cover test would let an
  // earlier box cover the grown root), and a box thinner than the tolerance on the old root's face
  for (const CoverTest cover : {CoverTest::kAllAxes, CoverTest::kThesisX1}) {
    KdTreeOptions o = opts(box(0, 0, 0, 8, 8, 8), 1);
    o.cover_test = cover;
    KdTree one(o), batch(o);
    one.addBox(box(20, 1, 1, 21, 2, 2), 3);
    batch.addBox(box(20, 1, 1, 21, 2, 2), 3);
    const std::vector<ValuedBox> span{{box(-8, -8, 0, 24, -7, 1), 5},
                                      {box(0, 10, 0, 1, 11, 1), 7},
                                      {box(0, 1, 1, 0.1, 2, 2), 9},
                                      {box(-1, 1, 1, -0.5, 2, 2), 11}};
    for (const auto& b : span) one.addBox(b.box, b.value);
    CHECK(batch.addBoxes(span) == span.size());
    CHECK(one.snapshot().preorder == batch.snapshot().preorder);
    CHECK(one.leafAt(Vec3(0.5, 20, 0.5))->value == batch.leafAt(Vec3(0.5, 20, 0.5))->value);
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0, 1), val(-900, 900);
  struct Config {
    AddMode mode;
    CoverTest cover;
    bool grow;
    SplitChildren children;
    ParentValue parent;
  };
  const std::vector<Config> configs{
      {AddMode::kSet, CoverTest::kAllAxes, true, SplitChildren::kInherit, ParentValue::kMean},
      {AddMode::kAdd, CoverTest::kAllAxes, true, SplitChildren::kInherit, ParentValue::kMax},
      {AddMode::kSet, CoverTest::kThesisX1, true, SplitChildren::kInitValue, ParentValue::kMean},
      {AddMode::kAdd, CoverTest::kThesisX1, false, SplitChildren::kInitValue, ParentValue::kMean},  // mark_border
      {AddMode::kSet, CoverTest::kAllAxes, false, SplitChildren::kInherit, ParentValue::kMax}};
  int k = 0;
  for (const auto& c : configs) {
    for (const double min_cell : {0.5, 1.0}) {
      KdTreeOptions o = opts(box(-16, -16, -8, 16, 16, 2), min_cell);  // the boxes reach past it
      o.add_mode = c.mode;
      o.cover_test = c.cover;
      o.grow = c.grow;
      o.outside = c.grow ? OutsideBoxes::kReject : OutsideBoxes::kMarkBorder;
      o.split_children = c.children;
      o.parent_value = c.parent;
      KdTree one(o), batch(o);
      for (int round = 0; round < 20; ++round) {
        // the boxes spread further every round: the root grows within later spans, not just the first
        const double reach = 10 + 4.0 * round;
        std::vector<ValuedBox> boxes;
        for (int j = 0; j < 60; ++j) {
          Vec3 lo(reach * (2 * unit(rng) - 1), reach * (2 * unit(rng) - 1), 0.3 * reach * (2 * unit(rng) - 1));
          if (j % 2 == 0) lo = (lo / min_cell).array().round() * min_cell;  // on the lattice, or off it
          // thick, or thinner than the cover tolerance (a fifth of a cell) on some axis
          Vec3 size(0.3 + 9 * unit(rng), 0.3 + 9 * unit(rng), 0.3 + 4 * unit(rng));
          if (j % 5 == 0) size[j % 3] = 0.05 * min_cell;
          if (j % 7 == 0) lo.x() = batch.rootBox().lo.x();  // on a face of the root as it is
          boxes.push_back({{lo, lo + size}, static_cast<int32_t>(val(rng))});
        }
        boxes.push_back({box(0, 0, 0, std::nan(""), 1, 1), 3});  // rejected, counted
        boxes.push_back({box(1e8, 0, 0, 1e8 + 1, 1, 1), 3});
        for (const auto& b : boxes) one.addBox(b.box, b.value, c.mode);
        CHECK(batch.addBoxes(boxes, c.mode) == boxes.size() - 2);
        if (round % 5 == 4) {
          one.conglomerate();
          batch.conglomerate();
        }
      }
      INFO("config " << k << ", min cell " << min_cell);
      const auto a = one.snapshot(), b = batch.snapshot();
      CHECK(a.preorder == b.preorder);  // the same nodes, splits and values, in the same order
      CHECK(a.root_box.lo == b.root_box.lo);
      CHECK(a.root_box.hi == b.root_box.hi);
      CHECK(one.rejectedBoxes() == batch.rejectedBoxes());
      CHECK(one.outsideBoxes() == batch.outsideBoxes());
      CHECK(one.nodeCount() == batch.nodeCount());
      CHECK(one.sameFunction(batch));
      if (c.grow) CHECK(batch.growSteps() > 4);
    }
    ++k;
  }
  // one version for the whole span, and changedSince sees every box of it
  KdTree t(opts(box(0, 0, 0, 16, 16, 16), 1));
  const uint32_t v0 = t.version();
  const std::vector<ValuedBox> two{{box(0, 0, 0, 1, 1, 1), 5}, {box(8, 8, 8, 9, 9, 9), 6}};
  CHECK(t.addBoxes(two) == 2);
  CHECK(t.version() == v0 + 1);
  int changed = 0;
  t.changedSince(v0, [&](const Leaf& l) { changed += l.value != 0; });
  CHECK(changed == 2);
}
