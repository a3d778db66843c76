// The global map's thesis mode against an oracle: a direct transcription of the
// thesis' appendix C.10-C.16 (kd-tree cells, split, add, conglomerate, update),
// with its `float` corners and pointer nodes. The thesis mode of KdTree
// (config/thesis.yaml: cover_test thesis_x1, split_children init_value, outside
// mark_border, add_mode add, merge_across_sign, grow off) must build the same
// tree, node for node, over a long random sequence of local-map updates and
// loose boxes; helimap's defaults must not (they depart on purpose).
#include "helimap/core/kd_tree.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <random>
#include <vector>

using namespace helimap::core;

namespace oracle7 {
// ---- appendix C.1, C.10-C.16, transcribed (feet) --------------------------------
constexpr double CUBE_ROOT_ONE_HALF = 0.793700526;
// C.1 prints `#define ABS(a) ((a)<0) ? -(a) : (a)`, without the outer
// parentheses; in C.15's `ABS(d) <= tol` that parses as `d < 0 ? -d : (d <= tol)`,
// which merges every pair whose child 0 is the smaller. The oracle follows the
// evident intent, |d| <= tol, unless abs_as_printed is set (docs/thesis-reproduction.md).
inline bool absWithin(int d, int tol, bool as_printed) {
  if (as_printed) return d < 0 ? (-d != 0) : (d <= tol);
  return (d < 0 ? -d : d) <= tol;
}

enum dimension { NONE, X, Y, Z };

struct global_map_cell {
  int occupied;
  float x0, y0, z0;
  float x1, y1, z1;
  dimension split;
  global_map_cell* parent;
  global_map_cell* child0;
  global_map_cell* child1;
};

struct global_map_ref {
  global_map_cell* tree = nullptr;
  int init_occupied = 0;
  float init_x0, init_y0, init_z0, init_x1, init_y1, init_z1;
  float min_cell_size = 5;
  int merge_tolerance = 3;
  int total_cells = 0;
  bool abs_as_printed = false;
  int errors = 0;  // "tree cell too small" (C.14 case 2): must stay 0
};

// C.11 (free_global_map_cells of C.10 and free() together)
void global_map_delete_tree(global_map_cell* tree) {
  if (tree == nullptr) return;
  if (tree->split != NONE) {
    global_map_delete_tree(tree->child0);
    global_map_delete_tree(tree->child1);
  }
  delete tree;
}

// C.12
void init_global_map(global_map_ref* map) {
  map->tree = new global_map_cell{};
  map->tree->occupied = map->init_occupied;
  map->tree->x0 = map->init_x0;
  map->tree->y0 = map->init_y0;
  map->tree->z0 = map->init_z0;
  map->tree->x1 = map->init_x1;
  map->tree->y1 = map->init_y1;
  map->tree->z1 = map->init_z1;
  map->tree->split = NONE;
  map->tree->parent = nullptr;
  map->tree->child0 = nullptr;
  map->tree->child1 = nullptr;
}

// C.13
dimension get_next_gmap_split(global_map_ref* map, global_map_cell* tree) {
  float double_min_size = 2.0 * map->min_cell_size;
  float x_span = tree->x1 - tree->x0;
  float y_span = tree->y1 - tree->y0;
  float z_span = tree->z1 - tree->z0;
  dimension split;
  if (x_span > y_span)
    if (x_span > z_span)
      if (x_span >= double_min_size)
        split = X;
      else
        split = NONE;
    else if (z_span >= double_min_size)
      split = Z;
    else
      split = NONE;
  else if (y_span > z_span)
    if (y_span >= double_min_size)
      split = Y;
    else
      split = NONE;
  else if (z_span >= double_min_size)
    split = Z;
  else
    split = NONE;
  return split;
}

int gmap_add_children(global_map_ref* map, global_map_cell* tree) {
  global_map_cell *child0, *child1;
  float split_plane;
  tree->split = get_next_gmap_split(map, tree);
  if (tree->split == NONE) return 0;
  child0 = tree->child0 = new global_map_cell{};
  child1 = tree->child1 = new global_map_cell{};
  child0->x0 = tree->x0;
  child0->y0 = tree->y0;
  child0->z0 = tree->z0;
  child0->x1 = tree->x1;
  child0->y1 = tree->y1;
  child0->z1 = tree->z1;
  child1->x0 = tree->x0;
  child1->y0 = tree->y0;
  child1->z0 = tree->z0;
  child1->x1 = tree->x1;
  child1->y1 = tree->y1;
  child1->z1 = tree->z1;
  if (tree->split == X) {
    split_plane = (tree->x0 + tree->x1) / 2.0f;
    child0->x1 = split_plane;
    child1->x0 = split_plane;
  } else if (tree->split == Y) {
    split_plane = (tree->y0 + tree->y1) / 2.0f;
    child0->y1 = split_plane;
    child1->y0 = split_plane;
  } else if (tree->split == Z) {
    split_plane = (tree->z0 + tree->z1) / 2.0f;
    child0->z1 = split_plane;
    child1->z0 = split_plane;
  }
  child0->parent = child1->parent = tree;
  child0->split = child1->split = NONE;
  child0->child0 = child1->child0 = nullptr;
  child0->child1 = child1->child1 = nullptr;
  child0->occupied = child1->occupied = map->init_occupied;
  map->total_cells++;
  return 1;
}

// C.14
void global_map_mark_cell(global_map_ref* map, global_map_cell* tree, int occupied) {
  tree->occupied += occupied;
  if (tree->split != NONE) {
    global_map_mark_cell(map, tree->child0, occupied);
    global_map_mark_cell(map, tree->child1, occupied);
  }
}

void global_map_add_cell(global_map_ref* map, global_map_cell* tree, float x0, float y0, float z0, float x1, float y1,
                         float z1, int occupied) {
  float min_cell_size = map->min_cell_size;
  float roundup = CUBE_ROOT_ONE_HALF * min_cell_size;
  float rounddown = min_cell_size - roundup;
  float split_plane;
  // 2)
  if (((tree->x1 - tree->x0) < min_cell_size) || ((tree->y1 - tree->y0) < min_cell_size) ||
      ((tree->z1 - tree->z0) < min_cell_size)) {
    ++map->errors;  // thout ("Error: tree cell too small; recursed too far\n")
    return;
  }
  // 3) as printed: x1 tested three times
  if ((x0 < (tree->x0 + rounddown)) && (y0 < (tree->y0 + rounddown)) && (z0 < (tree->z0 + rounddown)) &&
      (x1 >= (tree->x1 - rounddown)) && (x1 >= (tree->x1 - rounddown)) && (x1 >= (tree->x1 - rounddown))) {
    global_map_mark_cell(map, tree, occupied);
    return;
  }
  // 4)
  if (tree->split == NONE) {
    if (!gmap_add_children(map, tree)) {
      global_map_mark_cell(map, tree, occupied);
      return;
    }
  }
  if (tree->split == X) {
    split_plane = (tree->x0 + tree->x1) / 2.0f;
    if ((x0 < split_plane + rounddown) && (x1 < split_plane + rounddown)) {
      global_map_add_cell(map, tree->child0, x0, y0, z0, x1, y1, z1, occupied);
      return;
    } else if ((x0 >= split_plane - rounddown) && (x1 >= split_plane - rounddown)) {
      global_map_add_cell(map, tree->child1, x0, y0, z0, x1, y1, z1, occupied);
      return;
    }
    global_map_add_cell(map, tree->child0, x0, y0, z0, split_plane, y1, z1, occupied);
    global_map_add_cell(map, tree->child1, split_plane, y0, z0, x1, y1, z1, occupied);
  } else if (tree->split == Y) {
    split_plane = (tree->y0 + tree->y1) / 2.0f;
    if ((y0 < split_plane + rounddown) && (y1 < split_plane + rounddown)) {
      global_map_add_cell(map, tree->child0, x0, y0, z0, x1, y1, z1, occupied);
      return;
    } else if ((y0 >= split_plane - rounddown) && (y1 >= split_plane - rounddown)) {
      global_map_add_cell(map, tree->child1, x0, y0, z0, x1, y1, z1, occupied);
      return;
    }
    global_map_add_cell(map, tree->child0, x0, y0, z0, x1, split_plane, z1, occupied);
    global_map_add_cell(map, tree->child1, x0, split_plane, z0, x1, y1, z1, occupied);
  } else if (tree->split == Z) {
    split_plane = (tree->z0 + tree->z1) / 2.0f;
    if ((z0 < split_plane + rounddown) && (z1 < split_plane + rounddown)) {
      global_map_add_cell(map, tree->child0, x0, y0, z0, x1, y1, z1, occupied);
      return;
    } else if ((z0 >= split_plane - rounddown) && (z1 >= split_plane - rounddown)) {
      global_map_add_cell(map, tree->child1, x0, y0, z0, x1, y1, z1, occupied);
      return;
    }
    global_map_add_cell(map, tree->child0, x0, y0, z0, x1, y1, split_plane, occupied);
    global_map_add_cell(map, tree->child1, x0, y0, split_plane, x1, y1, z1, occupied);
  }
}

// C.15
void conglomerate_tree(global_map_ref* map, global_map_cell* parent) {
  global_map_cell *child0, *child1;
  if (parent->split == NONE) return;
  child0 = parent->child0;
  child1 = parent->child1;
  conglomerate_tree(map, child0);
  conglomerate_tree(map, child1);
  if ((child0->split != NONE) || (child1->split != NONE)) return;
  if (absWithin(child0->occupied - child1->occupied, map->merge_tolerance, map->abs_as_printed)) {
    parent->occupied = (int)(child0->occupied + child1->occupied) / 2;
    delete child0;
    delete child1;
    parent->child0 = nullptr;
    parent->child1 = nullptr;
    parent->split = NONE;
    map->total_cells--;
  }
}

// C.16, with the local map given as its corner, cell size, dims and cells
// (index = (i * y_cells + j) * z_cells + k, as the thesis' loop runs).
struct local_map_ref {
  double x, y, z;
  int x_cells, y_cells, z_cells;
  float cell_size;
  std::vector<int> cells;
};

void update_global_map(local_map_ref* local_map, global_map_ref* gmap) {
  int i, j, k;
  float x_corner, y_corner, z_corner;
  int index;
  float cell_size = local_map->cell_size;
  index = 0;
  x_corner = local_map->x;
  for (i = 0; i < local_map->x_cells; i++) {
    y_corner = local_map->y;
    for (j = 0; j < local_map->y_cells; j++) {
      z_corner = local_map->z;
      for (k = 0; k < local_map->z_cells; k++) {
        global_map_add_cell(gmap, gmap->tree, x_corner, y_corner, z_corner, x_corner + cell_size, y_corner + cell_size,
                            z_corner + cell_size, local_map->cells[index]);
        index++;
        z_corner += cell_size;
      }
      y_corner += cell_size;
    }
    x_corner += cell_size;
  }
  conglomerate_tree(gmap, gmap->tree);
}
}  // namespace oracle7

namespace {
struct OracleTree {
  oracle7::global_map_ref ref;
  explicit OracleTree(bool abs_as_printed = false) {
    ref.init_x0 = -300;
    ref.init_y0 = -300;
    ref.init_z0 = -60;
    ref.init_x1 = 300;
    ref.init_y1 = 300;
    ref.init_z1 = 5;
    ref.min_cell_size = 5;
    ref.merge_tolerance = 3;
    ref.abs_as_printed = abs_as_printed;
    oracle7::init_global_map(&ref);
  }
  ~OracleTree() { oracle7::global_map_delete_tree(ref.tree); }
  OracleTree(const OracleTree&) = delete;
  OracleTree& operator=(const OracleTree&) = delete;
};

KdTreeOptions thesisTreeFeet() {
  KdTreeOptions o;
  o.initial_box = {Vec3(-300, -300, -60), Vec3(300, 300, 5)};
  o.min_cell_size_m = 5;  // the unit is the caller's: feet here
  o.merge_tolerance = 3;
  o.init_value = 0;
  o.add_mode = AddMode::kAdd;
  o.merge_across_sign = true;
  o.split_policy = SplitPolicy::kLongestAxis;
  o.grow = false;
  o.cover_test = CoverTest::kThesisX1;
  o.split_children = SplitChildren::kInitValue;
  o.outside = OutsideBoxes::kMarkBorder;
  return o;
}

// Node for node: the same splits in pre-order, and every leaf the same box and value.
struct Diff {
  size_t nodes = 0, leaves = 0, structure = 0, boxes = 0, values = 0;
  [[nodiscard]] bool same() const { return structure == 0 && boxes == 0 && values == 0; }
};

Diff compare(const oracle7::global_map_cell* root, const KdTree& t) {
  Diff d;
  std::vector<const oracle7::global_map_cell*> pre;
  std::vector<const oracle7::global_map_cell*> st{root};
  while (!st.empty()) {
    const auto* c = st.back();
    st.pop_back();
    pre.push_back(c);
    if (c->split != oracle7::NONE) {
      st.push_back(c->child1);
      st.push_back(c->child0);
    }
  }
  const auto snap = t.snapshot();
  d.nodes = pre.size();
  if (snap.preorder.size() != pre.size()) {
    d.structure =
        1 + (snap.preorder.size() > pre.size() ? snap.preorder.size() - pre.size() : pre.size() - snap.preorder.size());
    return d;
  }
  std::vector<const oracle7::global_map_cell*> leaves;
  for (size_t i = 0; i < pre.size(); ++i) {
    const uint8_t axis = pre[i]->split == oracle7::NONE ? KdTree::kLeaf : static_cast<uint8_t>(pre[i]->split - 1);
    if (axis != snap.preorder[i].first) ++d.structure;
    if (axis == KdTree::kLeaf) leaves.push_back(pre[i]);
  }
  size_t k = 0;
  t.forEachLeaf([&](const Leaf& l) {  // pre-order, child 0 first
    if (k >= leaves.size()) {
      ++d.structure;
      return;
    }
    const auto* c = leaves[k++];
    const Box b{Vec3(c->x0, c->y0, c->z0), Vec3(c->x1, c->y1, c->z1)};
    if (b.lo != l.box.lo || b.hi != l.box.hi) ++d.boxes;
    if (c->occupied != l.value) ++d.values;
  });
  d.leaves = k;
  return d;
}

// One random local map of the thesis' size (30 x 30 x 3 cells of 4 ft), its
// corner where a helicopter flying over the block would put it: anywhere in
// +-330 ft (so some windows hang over the fixed box's edge), corners on a 1/64 ft
// grid (float and double then make the same comparisons: no corner lies within
// float rounding of a cell face +- rounddown).
oracle7::local_map_ref randomWindow(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  auto q = [](double v) { return std::round(v * 64) / 64; };
  oracle7::local_map_ref lm;
  lm.x_cells = 30;
  lm.y_cells = 30;
  lm.z_cells = 3;
  lm.cell_size = 4;
  lm.x = q(-390 + 660 * u(rng));
  lm.y = q(-390 + 660 * u(rng));
  lm.z = q(-52 + 44 * u(rng));
  lm.cells.resize(30 * 30 * 3);
  // a few walls of occupied cells in free space, unknown elsewhere
  const int wall_x = static_cast<int>(30 * u(rng)), wall_y = static_cast<int>(30 * u(rng));
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j)
      for (int k = 0; k < 3; ++k) {
        int& c = lm.cells[(i * 30 + j) * 3 + k];
        const double r = u(rng);
        if (i == wall_x || j == wall_y)
          c = r < 0.8 ? 3 * static_cast<int>(1 + 4 * u(rng)) : -1;
        else if (r < 0.55)
          c = -static_cast<int>(1 + 6 * u(rng));
        else
          c = 0;
      }
  return lm;
}

void addWindow(KdTree& t, const oracle7::local_map_ref& lm, bool full) {
  // the corners as C.16 computes them (float, accumulated)
  float xc = static_cast<float>(lm.x);
  int index = 0;
  for (int i = 0; i < lm.x_cells; ++i) {
    float yc = static_cast<float>(lm.y);
    for (int j = 0; j < lm.y_cells; ++j) {
      float zc = static_cast<float>(lm.z);
      for (int k = 0; k < lm.z_cells; ++k) {
        const float cs = lm.cell_size;
        t.addBox(Box{Vec3(xc, yc, zc), Vec3(xc + cs, yc + cs, zc + cs)}, lm.cells[index++]);
        zc += cs;
      }
      yc += lm.cell_size;
    }
    xc += lm.cell_size;
  }
  if (full)
    t.conglomerateFull();
  else
    t.conglomerate();
}
}  // namespace

TEST_CASE("global map thesis mode equals a transcription of appendix C.10-C.16 node for node", "[unit][thesis]") {
  OracleTree ref;
  KdTree incremental(thesisTreeFeet());  // helimap's incremental conglomeration
  KdTree full(thesisTreeFeet());         // a full pass, as C.16 does
  KdTree modern([] {                     // helimap's own rules on the same box
    KdTreeOptions o = thesisTreeFeet();
    o.cover_test = CoverTest::kAllAxes;
    o.split_children = SplitChildren::kInherit;
    return o;
  }());
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  size_t windows = 0, loose = 0, max_nodes = 0, modern_differs = 0;
  for (int update = 0; update < 120; ++update) {
    auto lm = randomWindow(rng);
    oracle7::update_global_map(&lm, &ref.ref);
    addWindow(incremental, lm, false);
    addWindow(full, lm, true);
    addWindow(modern, lm, false);
    ++windows;
    // loose boxes between updates: large ones (cut many times), thin ones
    // (short in y or z: where the thesis' x1-only test differs), some outside
    for (int b = 0; b < 6; ++b) {
      auto q = [](double v) { return static_cast<float>(std::round(v * 64) / 64); };
      const float x0 = q(-340 + 640 * u(rng)), y0 = q(-340 + 640 * u(rng)), z0 = q(-70 + 70 * u(rng));
      const float sx = q(1 + 120 * u(rng) * u(rng)), sy = q(1 + 120 * u(rng) * u(rng)), sz = q(1 + 30 * u(rng));
      const int v = static_cast<int>(-8 + 20 * u(rng));
      oracle7::global_map_add_cell(&ref.ref, ref.ref.tree, x0, y0, z0, x0 + sx, y0 + sy, z0 + sz, v);
      const Box box{Vec3(x0, y0, z0), Vec3(x0 + sx, y0 + sy, z0 + sz)};
      incremental.addBox(box, v);
      full.addBox(box, v);
      modern.addBox(box, v);
      ++loose;
    }
    oracle7::conglomerate_tree(&ref.ref, ref.ref.tree);
    incremental.conglomerate();
    full.conglomerateFull();
    modern.conglomerate();
    const Diff di = compare(ref.ref.tree, incremental);
    const Diff df = compare(ref.ref.tree, full);
    INFO("update " << update << ": oracle nodes " << di.nodes << ", structure " << di.structure << ", boxes "
                   << di.boxes << ", values " << di.values);
    REQUIRE(di.same());
    REQUIRE(df.same());
    // the thesis' total_cells counts splits less merges: internal nodes
    REQUIRE(size_t(ref.ref.total_cells) == incremental.nodeCount() / 2);
    max_nodes = std::max(max_nodes, di.nodes);
    if (!compare(ref.ref.tree, modern).same()) ++modern_differs;
  }
  std::cout << "appendix C.10-C.16 oracle: " << windows << " windows and " << loose << " loose boxes ("
            << windows * 2700 + loose << " additions), trees of up to " << max_nodes << " nodes, "
            << incremental.outsideBoxes() << " boxes partly outside the fixed box; helimap's defaults differ in "
            << modern_differs << " of " << windows << " steps" << std::endl;
  CHECK(ref.ref.errors == 0);
  CHECK(max_nodes > 2000);                // a tree of some size, not a handful of cells
  CHECK(incremental.outsideBoxes() > 0);  // windows over the edge were applied as the thesis does
  // the departures change the tree: the x1 test and the children's start value matter
  CHECK(modern_differs > 100);
}

TEST_CASE("thesis tree options each reproduce one line of appendix C", "[unit][thesis]") {
  SECTION("C.14 as printed tests x1 three times: a box short in y marks the whole cell") {
    KdTreeOptions o = thesisTreeFeet();
    KdTree thesis(o);
    o.cover_test = CoverTest::kAllAxes;
    KdTree allaxes(o);
    // a slab 600 ft long in x, only 10 ft of the 600 in y: the thesis marks the root
    const Box slab{Vec3(-300, -300, -60), Vec3(300, -290, 5)};
    thesis.addBox(slab, 6);
    allaxes.addBox(slab, 6);
    CHECK(thesis.nodeCount() == 1);
    CHECK(thesis.leafAt(Vec3(0, 200, -10))->value == 6);
    CHECK(allaxes.nodeCount() > 1);
    CHECK(allaxes.leafAt(Vec3(0, 200, -10))->value == 0);
  }
  SECTION("C.13: a split leaf's children start at init_occupied") {
    KdTreeOptions o = thesisTreeFeet();
    KdTree thesis(o);
    o.split_children = SplitChildren::kInherit;
    KdTree inherit(o);
    for (KdTree* t : {&thesis, &inherit}) {
      t->addBox(t->rootBox(), 9);                          // the whole root, one leaf
      t->addBox(Box{Vec3(0, 0, -10), Vec3(5, 5, -5)}, 3);  // split down to one min cell
    }
    CHECK(thesis.leafAt(Vec3(-200, -200, -30))->value == 0);  // what the root held is gone
    CHECK(inherit.leafAt(Vec3(-200, -200, -30))->value == 9);
    CHECK(thesis.leafAt(Vec3(2, 2, -7))->value == 3);
    CHECK(inherit.leafAt(Vec3(2, 2, -7))->value == 12);
  }
  SECTION("C.14 case 1: a box outside the fixed box marks the border cells nearest to it") {
    KdTreeOptions o = thesisTreeFeet();
    KdTree thesis(o);
    o.outside = OutsideBoxes::kReject;
    KdTree reject(o);
    const Box out{Vec3(320, 0, -20), Vec3(324, 4, -16)};
    CHECK(thesis.addBox(out, 3));
    CHECK_FALSE(reject.addBox(out, 3));
    CHECK(reject.rejectedBoxes() == 1);
    CHECK(thesis.outsideBoxes() == 1);
    const auto edge = thesis.leafAt(Vec3(298, 2, -18));
    REQUIRE(edge);
    CHECK(edge->value == 3);
    CHECK(edge->box.hi.x() == 300);
  }
  SECTION("C.15's ABS as printed would merge every pair whose first child is the smaller") {
    OracleTree intended, printed(true);
    int at_p[2];
    int i = 0;
    for (OracleTree* t : {&intended, &printed}) {
      // split down to the minimum cell at p, then make the last pair -1 (child 0) and 12 (child 1)
      oracle7::global_map_add_cell(&t->ref, t->ref.tree, 1, 1, -9, 2, 2, -8, 0);
      auto leafAt = [&](float x, float y, float z) {
        oracle7::global_map_cell* c = t->ref.tree;
        while (c->split != oracle7::NONE) {
          const float sp = c->split == oracle7::X   ? (c->x0 + c->x1) / 2
                           : c->split == oracle7::Y ? (c->y0 + c->y1) / 2
                                                    : (c->z0 + c->z1) / 2;
          const float v = c->split == oracle7::X ? x : c->split == oracle7::Y ? y : z;
          c = v < sp ? c->child0 : c->child1;
        }
        return c;
      };
      const oracle7::global_map_cell* par = leafAt(1.5f, 1.5f, -8.5f)->parent;
      REQUIRE(par != nullptr);
      const auto* c0 = par->child0;
      const auto* c1 = par->child1;
      const float px = c0->x0 + 0.5f, py = c0->y0 + 0.5f, pz = c0->z0 + 0.5f;  // c0 may be freed below
      oracle7::global_map_add_cell(&t->ref, t->ref.tree, c0->x0, c0->y0, c0->z0, c0->x1, c0->y1, c0->z1, -1);
      oracle7::global_map_add_cell(&t->ref, t->ref.tree, c1->x0, c1->y0, c1->z0, c1->x1, c1->y1, c1->z1, 12);
      oracle7::conglomerate_tree(&t->ref, t->ref.tree);
      at_p[i++] = leafAt(px, py, pz)->occupied;
    }
    CHECK(printed.ref.total_cells < intended.ref.total_cells);
    CHECK(at_p[0] == -1);
    CHECK(at_p[1] == 5);  // (-1 + 12) / 2: the obstacle averaged into its free neighbour
  }
}
