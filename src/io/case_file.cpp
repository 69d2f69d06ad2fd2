#include "io/case_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <toml++/toml.h>

namespace tangle {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A table of the case file whose keys are consumed one by one; finish() rejects
// whatever was not consumed, naming the line of the unknown key.
class Section {
 public:
  Section(const toml::table& t, std::string file, std::string name)
      : t_(t), file_(std::move(file)), name_(std::move(name)) {}

  [[noreturn]] void fail(const toml::node* node, const std::string& key,
                         const std::string& what) const {
    const auto line = node ? node->source().begin.line : t_.source().begin.line;
    throw CaseError(fmt::format("{}:{}: {}{}{}: {}", file_, line, name_.empty() ? "" : name_,
                                name_.empty() || key.empty() ? "" : ".", key, what));
  }

  bool has(const std::string& key) const { return t_.contains(key); }

  const toml::node* node(const std::string& key) {
    used_.insert(key);
    return t_.get(key);
  }

  double number(const std::string& key, std::optional<double> def, double lo = -kInf,
                double hi = kInf, bool open_lo = false) {
    const toml::node* n = node(key);
    if (!n) {
      if (!def) fail(nullptr, key, "required key is missing (a number)");
      return *def;
    }
    if (!n->is_number()) fail(n, key, "expected a number");
    const double v = n->value<double>().value();
    if (!(v >= lo) || !(v <= hi) || (open_lo && v == lo))
      fail(n, key, fmt::format("{} is out of range, expected {}{}, {}]", v, open_lo ? "(" : "[",
                               lo, hi));
    return v;
  }
  double positive(const std::string& key, std::optional<double> def) {
    return number(key, def, 0.0, kInf, true);
  }
  std::int64_t integer(const std::string& key, std::optional<std::int64_t> def, std::int64_t lo,
                       std::int64_t hi) {
    const toml::node* n = node(key);
    if (!n) {
      if (!def) fail(nullptr, key, "required key is missing (an integer)");
      return *def;
    }
    if (!n->is_integer()) fail(n, key, "expected an integer");
    const std::int64_t v = n->value<std::int64_t>().value();
    if (v < lo || v > hi) fail(n, key, fmt::format("{} is out of range, expected [{}, {}]", v, lo, hi));
    return v;
  }
  bool boolean(const std::string& key, bool def) {
    const toml::node* n = node(key);
    if (!n) return def;
    if (!n->is_boolean()) fail(n, key, "expected true or false");
    return n->value<bool>().value();
  }
  std::string string(const std::string& key, std::optional<std::string> def,
                     const std::vector<std::string>& allowed = {}) {
    const toml::node* n = node(key);
    if (!n) {
      if (!def) fail(nullptr, key, "required key is missing (a string)");
      return *def;
    }
    if (!n->is_string()) fail(n, key, "expected a string");
    std::string v = n->value<std::string>().value();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "\"" : ", \"") + a + "\"";
      fail(n, key, fmt::format("\"{}\" is not one of {}", v, list));
    }
    return v;
  }
  Vec3 vec3(const std::string& key, const Vec3& def) {
    const toml::node* n = node(key);
    if (!n) return def;
    const toml::array* a = n->as_array();
    if (!a || a->size() != 3) fail(n, key, "expected an array of 3 numbers");
    Vec3 v;
    for (int i = 0; i < 3; ++i) {
      const toml::node& e = *a->get(i);
      if (!e.is_number()) fail(&e, key, "expected an array of 3 numbers");
      v[i] = e.value<double>().value();
    }
    return v;
  }
  const toml::table* table(const std::string& key, bool required) {
    const toml::node* n = node(key);
    if (!n) {
      if (required) fail(nullptr, key, "required table is missing");
      return nullptr;
    }
    if (!n->is_table()) fail(n, key, "expected a table");
    return n->as_table();
  }
  Section sub(const toml::table& t, const std::string& key) const {
    return Section(t, file_, name_.empty() ? key : name_ + "." + key);
  }
  void finish() const {
    for (auto&& [k, v] : t_) {
      if (!used_.count(std::string(k.str()))) {
        const auto line = k.source().begin.line;
        throw CaseError(fmt::format("{}:{}: unknown key '{}{}{}'", file_, line, name_,
                                    name_.empty() ? "" : ".", k.str()));
      }
    }
  }
  const std::string& file() const { return file_; }

 private:
  const toml::table& t_;
  std::string file_, name_;
  std::set<std::string> used_;
};

MaterialSpec parse_material(Section& s) {
  MaterialSpec m;
  m.en = s.number("en", std::nullopt, 0.0, 1.0, true);
  m.mu = s.number("mu", std::nullopt, 0.0, 10.0);
  m.mu_r = s.number("mu_r", 0.0, 0.0, 10.0);
  m.exact_restitution = s.string("damping", "eq17", {"eq17", "exact"}) == "exact";
  const bool direct = s.has("kn");
  const bool procedure = s.has("delta_max") || s.has("v_max") || s.has("et");
  if (direct && procedure)
    s.fail(s.node("kn"), "kn",
           "give either the coefficients (kn, kt, gamma_t) or the procedure inputs "
           "(et, delta_max, v_max), not both");
  if (direct) {
    m.kn = s.positive("kn", std::nullopt);
    m.kt = s.number("kt", std::nullopt, 0.0);
    m.gamma_t = s.number("gamma_t", std::nullopt, 0.0);
    m.kr = s.number("kr", -1.0, 0.0);
    m.eta_r = s.number("eta_r", -1.0, 0.0);
  } else {
    m.from_procedure = true;
    m.et = s.number("et", std::nullopt, 0.0, 1.0, true);
    m.delta_max = s.positive("delta_max", std::nullopt);
    m.v_max = s.positive("v_max", std::nullopt);
  }
  s.finish();
  return m;
}

// [[particles.pieces]] of a composite: each a convex piece with its pose.
std::vector<TypeSpec::PieceSpec> parse_pieces(Section& s) {
  const toml::node* n = s.node("pieces");
  if (!n) s.fail(nullptr, "pieces", "required for a composite: an array of tables [[particles.pieces]]");
  const toml::array* a = n->as_array();
  if (!a || a->empty() || !a->is_array_of_tables())
    s.fail(n, "pieces", "expected an array of tables [[particles.pieces]]");
  std::vector<TypeSpec::PieceSpec> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    Section p = s.sub(*a->get(i)->as_table(), fmt::format("pieces[{}]", i));
    TypeSpec::PieceSpec ps;
    ps.shape = p.string("shape", std::nullopt, {"sphere", "box", "cylinder", "polyhedron"});
    ps.position = p.vec3("position", Vec3::Zero());
    ps.rotation = p.vec3("rotation", Vec3::Zero());
    double smallest = 0.0;
    if (ps.shape == "sphere") {
      ps.radius = p.positive("radius", std::nullopt);
      smallest = 2.0 * ps.radius;
    } else if (ps.shape == "box") {
      ps.size = p.vec3("size", Vec3::Zero());
      if (!(ps.size.minCoeff() > 0.0)) p.fail(p.node("size"), "size", "expected 3 positive edge lengths [m]");
      smallest = ps.size.minCoeff();
    } else if (ps.shape == "cylinder") {
      ps.radius = p.positive("radius", std::nullopt);
      ps.height = p.positive("height", std::nullopt);
      smallest = std::min(2.0 * ps.radius, ps.height);
    } else {
      const toml::node* vn = p.node("vertices");
      const toml::array* va = vn ? vn->as_array() : nullptr;
      if (!va || va->size() < 4 || va->size() > 64)
        p.fail(vn, "vertices", "expected an array of 4 to 64 vertices [[x, y, z], ...] [m]");
      Vec3 lo = Vec3::Constant(kInf), hi = -lo;
      for (std::size_t k = 0; k < va->size(); ++k) {
        const toml::array* v = va->get(k)->as_array();
        if (!v || v->size() != 3) p.fail(va->get(k), "vertices", "each vertex is an array of 3 numbers");
        Vec3 x;
        for (int d = 0; d < 3; ++d) {
          if (!v->get(d)->is_number()) p.fail(v->get(d), "vertices", "each vertex is an array of 3 numbers");
          x[d] = v->get(d)->value<double>().value();
        }
        ps.vertices.push_back(x);
        lo = lo.cwiseMin(x);
        hi = hi.cwiseMax(x);
      }
      smallest = (hi - lo).minCoeff();
      if (!(smallest > 0.0)) p.fail(vn, "vertices", "the polyhedron is flat (zero extent along an axis)");
    }
    ps.crust = p.number("crust", -1.0, 0.0, kInf, true);
    if (p.has("crust") && ps.shape != "sphere" && ps.crust >= 0.5 * smallest)
      p.fail(p.node("crust"), "crust", fmt::format("must be below half the piece's smallest dimension ({} m)", 0.5 * smallest));
    p.finish();
    out.push_back(std::move(ps));
  }
  return out;
}

}  // namespace

ParticleType make_type(const TypeSpec& t) {
  if (t.shape == "sphere") return make_sphere_type(t.name, t.radius, t.density);
  if (t.shape == "composite") {
    std::vector<Piece> pieces;
    for (const TypeSpec::PieceSpec& ps : t.pieces) {
      Piece p;
      if (ps.shape == "sphere") {
        p = sphere_piece(ps.radius);
      } else if (ps.shape == "box") {
        p = box_piece(0.5 * ps.size, ps.crust >= 0.0 ? ps.crust : default_crust(ps.size.minCoeff()));
      } else if (ps.shape == "cylinder") {
        p = cylinder_piece(ps.radius, 0.5 * ps.height,
                           ps.crust >= 0.0 ? ps.crust : default_crust(std::min(2.0 * ps.radius, ps.height)));
      } else {
        Vec3 lo = ps.vertices[0], hi = ps.vertices[0];
        for (const Vec3& v : ps.vertices) {
          lo = lo.cwiseMin(v);
          hi = hi.cwiseMax(v);
        }
        p = polyhedron_piece(ps.vertices, ps.crust >= 0.0 ? ps.crust : default_crust((hi - lo).minCoeff()));
      }
      const double angle = ps.rotation.norm();
      const Mat3 r = angle > 0.0 ? Mat3(Eigen::AngleAxisd(angle, ps.rotation / angle)) : Mat3::Identity();
      p.position = ps.position;
      p.rotation = r * p.rotation;
      pieces.push_back(std::move(p));
    }
    return make_composite_type(t.name, std::move(pieces), t.density);
  }
  if (t.shape == "cross")
    return make_cross_type(t.name, t.arm_length, t.arm_width, t.thickness, t.density, t.crust);
  if (t.shape == "box") {
    const double c = t.crust >= 0.0 ? t.crust : default_crust(t.size.minCoeff());
    return make_composite_type(t.name, {box_piece(0.5 * t.size, c)}, t.density);
  }
  const double r = t.shape == "coin" ? 0.5 * t.diameter : t.radius;
  const double h = t.shape == "coin" ? t.thickness : t.height;
  const double c = t.crust >= 0.0 ? t.crust : default_crust(std::min(2.0 * r, h));
  return make_composite_type(t.name, {cylinder_piece(r, 0.5 * h, c)}, t.density);
}

MaterialSpec parse_material_string(const std::string& text, const std::string& where) {
  toml::table t;
  try {
    t = toml::parse(std::string_view(text), std::string_view(where));
  } catch (const toml::parse_error& e) {
    throw CaseError(fmt::format("{}:{}: {}", where, e.source().begin.line, e.description()));
  }
  Section s(t, where, "");
  return parse_material(s);
}

namespace {
void apply_override(toml::table& root, const std::string& path, const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw CaseError(fmt::format("--set {}: expected table.key=value", text));
  const std::string dotted = text.substr(0, eq);
  const std::string value = text.substr(eq + 1);
  toml::table parsed;
  try {
    const std::string doc = "v = " + value;
    parsed = toml::parse(std::string_view(doc), std::string_view("--set"));
  } catch (const toml::parse_error& e) {
    throw CaseError(fmt::format("--set {}: the value is not TOML ({}); strings need quotes",
                                text, e.description()));
  }
  toml::table* t = &root;
  std::size_t start = 0;
  for (;;) {
    const auto dot = dotted.find('.', start);
    const std::string key = dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (dot == std::string::npos) {
      t->insert_or_assign(key, *parsed.get("v"));
      return;
    }
    toml::node* n = t->get(key);
    if (!n) {
      t->insert(key, toml::table{});
      n = t->get(key);
    }
    if (!n->is_table())
      throw CaseError(fmt::format("--set {}: '{}' in {} is not a table", text, key, path));
    t = n->as_table();
    start = dot + 1;
  }
}
}  // namespace

namespace {
CaseConfig parse_case(toml::table& root, const std::string& path, const std::string& name,
                      const std::vector<std::string>& overrides) {
  for (const std::string& o : overrides) apply_override(root, path, o);
  CaseConfig c;
  c.path = path;
  c.name = name;
  {
    std::ostringstream os;
    os << toml::toml_formatter(root);
    c.text = os.str();
  }
  Section top(root, path, "");

  {
    Section s = top.sub(*top.table("simulation", true), "simulation");
    c.sim.dt = s.positive("dt", std::nullopt);
    c.sim.gravity = s.vec3("gravity", Vec3(0.0, 0.0, -9.81));
    c.sim.memory = s.boolean("memory", true);
    c.sim.contact_model = s.string("contact_model", std::string("patch"), {"patch", "point"}) == "point"
                              ? ContactModel::Point
                              : ContactModel::Patch;
    c.sim.skin = s.number("skin", -1.0, 0.0, kInf, true);
    c.sim.allow_large_dt = s.boolean("allow_large_dt", false);
    c.threads = static_cast<int>(s.integer("threads", 0, 0, 4096));
    c.seed = static_cast<std::uint64_t>(s.integer("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
    c.check_interval = s.positive("check_interval", 1e-3);
    s.finish();
  }

  {
    const toml::node* n = top.node("particles");
    if (!n) top.fail(nullptr, "particles", "required: at least one [[particles]] type");
    const toml::array* a = n->as_array();
    if (!a || a->empty() || !a->is_array_of_tables())
      top.fail(n, "particles", "expected an array of tables [[particles]]");
    for (std::size_t i = 0; i < a->size(); ++i) {
      const toml::table& t = *a->get(i)->as_table();
      Section s = top.sub(t, fmt::format("particles[{}]", i));
      TypeSpec ts;
      ts.name = s.string("name", std::nullopt);
      ts.shape = s.string("shape", std::nullopt, {"sphere", "cross", "box", "cylinder", "coin", "composite"});
      ts.density = s.positive("density", std::nullopt);
      if (ts.shape == "sphere") {
        ts.radius = s.positive("radius", std::nullopt);
      } else if (ts.shape == "cross") {
        ts.arm_length = s.positive("arm_length", ts.arm_length);
        ts.arm_width = s.positive("arm_width", ts.arm_width);
        ts.thickness = s.positive("thickness", ts.thickness);
        if (ts.arm_width > ts.arm_length)
          s.fail(s.node("arm_width"), "arm_width", "must not exceed arm_length");
      } else if (ts.shape == "coin") {
        ts.diameter = s.positive("diameter", ts.diameter);
        ts.thickness = s.positive("thickness", ts.thickness);
      } else if (ts.shape == "box") {
        ts.size = s.vec3("size", Vec3::Zero());
        if (!(ts.size.minCoeff() > 0.0)) s.fail(s.node("size"), "size", "expected 3 positive edge lengths [m]");
      } else if (ts.shape == "composite") {
        ts.pieces = parse_pieces(s);
      } else {
        ts.radius = s.positive("radius", std::nullopt);
        ts.height = s.positive("height", std::nullopt);
      }
      if (ts.shape != "sphere" && ts.shape != "composite") {
        ts.crust = s.number("crust", -1.0, 0.0, kInf, true);
        const double smallest = ts.shape == "cross" ? std::min(ts.arm_width, ts.thickness)
                                : ts.shape == "coin" ? std::min(ts.diameter, ts.thickness)
                                : ts.shape == "box"  ? ts.size.minCoeff()
                                                     : std::min(2 * ts.radius, ts.height);
        if (s.has("crust") && ts.crust >= 0.5 * smallest)
          s.fail(s.node("crust"), "crust", fmt::format("must be below half the smallest dimension ({} m)", 0.5 * smallest));
      }
      for (const TypeSpec& o : c.types)
        if (o.name == ts.name) s.fail(s.node("name"), "name", "duplicate particle type name");
      s.finish();
      c.types.push_back(ts);
    }
  }

  {
    Section m = top.sub(*top.table("materials", true), "materials");
    Section pp = m.sub(*m.table("particle_particle", true), "particle_particle");
    c.particle_particle = parse_material(pp);
    Section pw = m.sub(*m.table("particle_wall", true), "particle_wall");
    c.particle_wall = parse_material(pw);
    m.finish();
  }

  if (const toml::table* t = top.table("box", false)) {
    Section s = top.sub(*t, "box");
    c.box_length = s.positive("length", c.box_length);
    c.box_width = s.positive("width", c.box_width);
    c.box_height = s.positive("height", c.box_height);
    s.finish();
  }

  if (const toml::table* t = top.table("gate", false)) {
    Section s = top.sub(*t, "gate");
    c.gate_x = s.number("x", std::nullopt, 0.0, c.box_length, true);
    const std::string motion = s.string("motion", "instant", {"instant", "lift"});
    c.gate = motion == "lift" ? GateMotion::Lift : GateMotion::Instant;
    c.gate_acceleration = s.positive("acceleration", c.gate_acceleration);
    c.gate_max_speed = s.positive("max_speed", c.gate_max_speed);
    c.gate_friction = s.boolean("friction", true);
    s.finish();
  }

  {
    Section s = top.sub(*top.table("fill", true), "fill");
    c.fill_type = s.string("type", std::nullopt);
    bool found = false;
    for (const TypeSpec& t : c.types) found = found || t.name == c.fill_type;
    if (!found) s.fail(s.node("type"), "type", fmt::format("no [[particles]] type named \"{}\"", c.fill_type));
    c.pour = top.has("pour");
    if (c.pour && s.has("height")) {
      c.fill_height = s.positive("height", std::nullopt);
      c.fill_count = static_cast<std::size_t>(s.integer("count", 100000000, 1, 100000000));
    } else {
      if (s.has("height"))
        s.fail(s.node("height"), "height", "a target height needs pouring: add a [pour] table");
      c.fill_count = static_cast<std::size_t>(s.integer("count", std::nullopt, 1, 100000000));
    }
    const double default_len = c.gate == GateMotion::None ? c.box_length : c.gate_x;
    c.fill_length = s.number("length", default_len, 0.0, c.box_length, true);
    c.fill_width = s.number("width", c.box_width, 0.0, c.box_width, true);
    c.fill_gap = s.number("gap", c.fill_gap, 0.0, 10.0);
    c.fill_speed = s.number("speed", c.fill_speed, 0.0);
    s.finish();
  }

  if (const toml::table* t = top.table("pour", false)) {
    Section s = top.sub(*t, "pour");
    c.pour_batch = static_cast<std::size_t>(s.integer("batch", static_cast<std::int64_t>(c.pour_batch), 1, 10000000));
    c.pour_interval = s.positive("interval", c.pour_interval);
    c.pour_drop = s.number("drop", c.pour_drop, 0.0);
    c.pour_band = s.positive("band", c.pour_band);
    c.pour_speed = s.number("speed", c.pour_speed, 0.0);
    c.pour_slow_speed = s.positive("slow_speed", c.pour_slow_speed);
    s.finish();
  }

  if (const toml::table* t = top.table("settle", false)) {
    Section s = top.sub(*t, "settle");
    c.settle_rest_speed = s.number("rest_speed", c.settle_rest_speed, 0.0);
    c.settle_t_max = s.positive("t_max", c.settle_t_max);
    c.settle_rest_window = s.number("rest_window", c.settle_rest_window, 0.0);
    s.finish();
  }
  if (const toml::table* t = top.table("run", false)) {
    Section s = top.sub(*t, "run");
    c.run_rest_speed = s.positive("rest_speed", c.run_rest_speed);
    c.run_t_min = s.number("t_min", c.run_t_min, 0.0);
    c.run_t_max = s.positive("t_max", c.run_t_max);
    c.run_rest_window = s.number("rest_window", c.run_rest_window, 0.0);
    s.finish();
  }
  c.output_dir = "runs/" + c.name;
  if (const toml::table* t = top.table("output", false)) {
    Section s = top.sub(*t, "output");
    c.output_dir = s.string("dir", c.output_dir);
    c.snapshot_interval = s.number("snapshot_interval", c.snapshot_interval, 0.0);
    s.finish();
  }
  if (const toml::table* t = top.table("checkpoint", false)) {
    Section s = top.sub(*t, "checkpoint");
    c.checkpoint_steps = static_cast<std::uint64_t>(
        s.integer("every_steps", 0, 0, std::numeric_limits<std::int64_t>::max()));
    c.checkpoint_seconds = s.number("every_seconds", c.checkpoint_seconds, 0.0);
    c.checkpoint_keep = static_cast<std::size_t>(s.integer("keep", 3, 1, 1000));
    s.finish();
  }
  top.finish();
  return c;
}
}  // namespace

CaseConfig load_case(const std::string& path, const std::vector<std::string>& overrides) {
  if (!std::filesystem::exists(path)) throw CaseError(fmt::format("{}: no such file", path));
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw CaseError(fmt::format("{}:{}: TOML syntax error: {}", path, e.source().begin.line,
                                e.description()));
  }
  return parse_case(root, path, std::filesystem::path(path).stem().string(), overrides);
}

CaseConfig load_case_text(const std::string& text, const std::string& source,
                          const std::string& name, const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(source));
  } catch (const toml::parse_error& e) {
    throw CaseError(fmt::format("{}:{}: TOML syntax error: {}", source, e.source().begin.line,
                                e.description()));
  }
  return parse_case(root, source, name, overrides);
}

}  // namespace tangle
