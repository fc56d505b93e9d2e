#include "fovea/graph.hpp"

#include <tinyxml2.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <set>
#include <sstream>
#include <string_view>

namespace fovea {
namespace {

namespace fs = std::filesystem;

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

// One file being read: its path, its args' values, and where diagnostics go.
struct FileScope {
  std::string file;
  int instance = 0;  // which reading of a file (one file may be included twice)
  std::map<std::string, std::string> args;
  std::vector<Diagnostic>* diagnostics;

  SourceLocation at(const tinyxml2::XMLElement* e) const { return {file, e->GetLineNum()}; }
  void error(const tinyxml2::XMLElement* e, std::string message) const {
    diagnostics->push_back({at(e), std::move(message)});
  }
};

// tinyxml2's error text repeats its enum name and the line; keep what a user needs.
std::string syntax_error_text(const tinyxml2::XMLDocument& doc) {
  std::string what;
  switch (doc.ErrorID()) {
    case tinyxml2::XML_ERROR_MISMATCHED_ELEMENT:
      what = "an element is not closed (or closed by the wrong tag)";
      break;
    case tinyxml2::XML_ERROR_PARSING_ATTRIBUTE:
      what = "malformed attribute (values need quotes)";
      break;
    case tinyxml2::XML_ERROR_PARSING_ELEMENT:
      what = "malformed element";
      break;
    case tinyxml2::XML_ERROR_EMPTY_DOCUMENT:
      what = "the file is empty";
      break;
    default:
      what = doc.ErrorName();
  }
  const std::string detail = doc.ErrorStr() ? doc.ErrorStr() : "";
  if (const auto at = detail.find("XMLElement name="); at != std::string::npos) {
    what += ": <" + detail.substr(at + 16) + ">";
  }
  return "XML syntax error: " + what;
}

class Reader {
 public:
  Reader(GraphSpec& graph, std::vector<Diagnostic>& diagnostics)
      : graph_(graph), diagnostics_(diagnostics) {}

  void read_top(const std::string& file, const std::map<std::string, std::string>& cli_args) {
    tinyxml2::XMLDocument doc;
    const tinyxml2::XMLElement* root = load(file, doc, SourceLocation{});
    if (root == nullptr) return;
    FileScope scope{file, ++instances_, {}, &diagnostics_};
    resolve_args(scope, root, cli_args, /*from_cli=*/true, SourceLocation{});
    graph_.name = required(scope, root, "name");
    check_attributes(scope, root, {"name", "namespace"});
    if (auto ns = optional(scope, root, "namespace")) {
      graph_.topic_namespace = *ns;
      graph_.namespace_where = scope.at(root);
      if (auto why = namespace_error(*ns); !why.empty()) scope.error(root, "<graph> namespace " + why);
    }
    for (const auto& a : declared_args_) graph_.args.push_back(a);
    graph_.arg_values = scope.args;
    stack_.push_back(canonical_or_given(file));
    read_body(scope, root, /*top=*/true);
  }

 private:
  // The filesystem's error overloads: a path the system refuses (a name longer than NAME_MAX, a
  // component that is a file) is then reported by load(), where it is read, and never thrown
  // (reproducer in tests/fuzz/regressions/graph_fuzz/).
  static std::string canonical_or_given(const fs::path& path) {
    std::error_code ec;
    const fs::path canonical = fs::weakly_canonical(path, ec);
    return (ec ? path.lexically_normal() : canonical).string();
  }

  const tinyxml2::XMLElement* load(const std::string& file, tinyxml2::XMLDocument& doc,
                                   const SourceLocation& from) {
    std::error_code ec;
    if (!fs::exists(file, ec)) {
      diagnostics_.push_back({from, "graph file '" + file + "' " +
                                        (ec ? "cannot be read: " + ec.message() : "does not exist")});
      return nullptr;
    }
    if (doc.LoadFile(file.c_str()) != tinyxml2::XML_SUCCESS) {
      diagnostics_.push_back({{file, doc.ErrorLineNum()}, syntax_error_text(doc)});
      return nullptr;
    }
    const tinyxml2::XMLElement* root = doc.RootElement();
    if (root == nullptr || std::string_view(root->Name()) != "graph") {
      diagnostics_.push_back({{file, root ? root->GetLineNum() : 1},
                              std::string("the root element must be <graph>, not <") +
                                  (root ? root->Name() : "") + ">"});
      return nullptr;
    }
    return root;
  }

  // Collects the file's <arg> declarations and resolves their values: from the command line (top
  // file) or from <include><arg/></include> (included files), else the default.
  void resolve_args(FileScope& scope, const tinyxml2::XMLElement* root,
                    const std::map<std::string, std::string>& given, bool from_cli,
                    const SourceLocation& given_at) {
    std::vector<std::string> declared;
    for (auto* e = root->FirstChildElement("arg"); e; e = e->NextSiblingElement("arg")) {
      check_attributes(scope, e, {"name", "default", "doc", "choices"});
      const char* name = e->Attribute("name");
      if (name == nullptr) {
        scope.error(e, "<arg> needs a name attribute");
        continue;
      }
      if (std::find(declared.begin(), declared.end(), name) != declared.end()) {
        scope.error(e, std::string("arg '") + name + "' is declared twice");
        continue;
      }
      declared.push_back(name);
      ArgSpec spec{name, std::nullopt, e->Attribute("doc") ? e->Attribute("doc") : "", {}, scope.at(e)};
      // A default may use $(dir) and the args declared before it.
      if (auto d = optional(scope, e, "default")) spec.default_value = *d;
      if (auto it = given.find(name); it != given.end()) {
        scope.args[name] = it->second;
      } else if (spec.default_value) {
        scope.args[name] = *spec.default_value;
      } else {
        scope.error(e, std::string("arg '") + name + "' has no default and was not given" +
                           (from_cli ? std::string("; pass --arg ") + name + "=VALUE"
                                     : std::string(" by the <include> at ") + given_at.str()));
      }
      // choices="a b c": the value, given or default, must be one of them (a typo in --arg
      // hal=rea would otherwise switch every hal-dependent element off).
      if (const char* c = e->Attribute("choices")) {
        std::istringstream words(c);
        for (std::string w; words >> w;) spec.choices.push_back(w);
        const auto value = scope.args.find(name);
        if (value != scope.args.end() &&
            std::find(spec.choices.begin(), spec.choices.end(), value->second) == spec.choices.end()) {
          scope.error(e, std::string("arg '") + name + "' = '" + value->second + "' is not one of: " +
                             join(spec.choices));
        }
      }
      if (from_cli) declared_args_.push_back(spec);
    }
    for (const auto& [name, value] : given) {
      if (std::find(declared.begin(), declared.end(), name) == declared.end()) {
        std::string msg = "unknown arg '" + name + "'";
        msg += declared.empty() ? "; the graph declares no args"
                                : "; declared args: " + join(declared);
        diagnostics_.push_back({from_cli ? SourceLocation{scope.file, root->GetLineNum()} : given_at,
                                (from_cli ? "--arg: " : "") + msg});
      }
    }
  }

  void read_body(FileScope& scope, const tinyxml2::XMLElement* root, bool top) {
    for (auto* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
      const std::string_view tag = e->Name();
      if (tag == "arg") continue;
      if (!enabled(scope, e)) continue;
      if (tag == "process") {
        read_process(scope, e);
      } else if (tag == "include") {
        read_include(scope, e);
      } else if (tag == "clock" || tag == "dds") {
        if (!top) {
          scope.error(e, "<" + std::string(tag) + "> may only appear in the top-level graph file");
        } else if (tag == "clock") {
          read_clock(scope, e);
        } else {
          read_dds(scope, e);
        }
      } else {
        scope.error(e, "unknown element <" + std::string(tag) +
                           "> in <graph>; valid elements: arg, clock, dds, include, process");
      }
    }
  }

  void read_clock(FileScope& scope, const tinyxml2::XMLElement* e) {
    check_attributes(scope, e, {"source", "topic", "if", "unless"});
    graph_.clock.where = scope.at(e);
    graph_.clock.source = optional(scope, e, "source").value_or("system");
    graph_.clock.topic = optional(scope, e, "topic").value_or("fovea/clock");
    if (graph_.clock.source != "system" && graph_.clock.source != "topic") {
      scope.error(e, "<clock> source '" + graph_.clock.source + "' is not one of: system, topic");
    }
  }

  void read_dds(FileScope& scope, const tinyxml2::XMLElement* e) {
    check_attributes(scope, e, {"profiles", "participant", "statistics", "discovery_server",
                                "security", "if", "unless"});
    graph_.dds.where = scope.at(e);
    if (auto p = optional(scope, e, "profiles")) {
      fs::path path(*p);
      if (path.is_relative()) path = fs::path(scope.file).parent_path() / path;
      graph_.dds.profiles_file = path.lexically_normal().string();
      std::error_code ec;
      if (!fs::exists(path, ec)) {
        scope.error(e, "<dds> profiles file '" + graph_.dds.profiles_file + "' " +
                           (ec ? "cannot be read: " + ec.message() : "does not exist"));
      }
    }
    graph_.dds.participant_profile = optional(scope, e, "participant").value_or("");
    const std::string statistics = optional(scope, e, "statistics").value_or("off");
    if (statistics != "on" && statistics != "off") {
      scope.error(e, "<dds> statistics = '" + statistics + "' is not one of: on, off");
    }
    graph_.dds.statistics = statistics == "on";
    if (auto servers = optional(scope, e, "discovery_server")) {
      std::vector<DiscoveryServer> parsed;
      std::string why;
      if (!parse_discovery_servers(*servers, parsed, why)) {
        scope.error(e, "<dds> discovery_server " + why);
      }
      graph_.dds.discovery_server = *servers;
    }
    // security="DIR" (usually $(arg security), given on the command line): relative to the
    // working directory, as a path typed there is. Empty: DDS Security off.
    if (auto dir = optional(scope, e, "security"); dir && !dir->empty()) {
      graph_.dds.security_dir = fs::absolute(*dir).lexically_normal().string();
      std::error_code ec;
      if (!fs::is_directory(graph_.dds.security_dir, ec)) {
        scope.error(e, "<dds> security folder '" + graph_.dds.security_dir +
                           "' does not exist; scripts/make-certs DIR makes one");
      } else {
        for (const char* f : {"identity_ca.pem", "permissions_ca.pem", "governance.smime"}) {
          if (!fs::is_regular_file(fs::path(graph_.dds.security_dir) / f, ec)) {
            scope.error(e, "<dds> security folder '" + graph_.dds.security_dir + "' has no " + f +
                               "; scripts/make-certs DIR makes it");
          }
        }
      }
    }
  }

  void read_include(FileScope& scope, const tinyxml2::XMLElement* e) {
    check_attributes(scope, e, {"file", "if", "unless"});
    const std::string rel = required(scope, e, "file");
    if (rel.empty()) return;
    fs::path path(rel);
    if (path.is_relative()) path = fs::path(scope.file).parent_path() / path;
    const std::string file = path.lexically_normal().string();
    const std::string canonical = canonical_or_given(path);
    if (std::find(stack_.begin(), stack_.end(), canonical) != stack_.end()) {
      scope.error(e, "include cycle: '" + file + "' is already being read");
      return;
    }
    std::map<std::string, std::string> given;
    for (auto* a = e->FirstChildElement(); a; a = a->NextSiblingElement()) {
      if (std::string_view(a->Name()) != "arg") {
        scope.error(a, std::string("unknown element <") + a->Name() + "> in <include>; valid elements: arg");
        continue;
      }
      check_attributes(scope, a, {"name", "value"});
      std::string name = required(scope, a, "name");
      std::string value = required(scope, a, "value");
      if (!name.empty()) given[name] = value;
    }
    tinyxml2::XMLDocument doc;
    const tinyxml2::XMLElement* root = load(file, doc, scope.at(e));
    if (root == nullptr) return;
    FileScope inner{file, ++instances_, {}, &diagnostics_};
    resolve_args(inner, root, given, /*from_cli=*/false, scope.at(e));
    stack_.push_back(canonical);
    read_body(inner, root, /*top=*/false);
    stack_.pop_back();
  }

  void read_process(FileScope& scope, const tinyxml2::XMLElement* e) {
    check_attributes(scope, e, {"name", "restart", "restart_backoff_ms", "max_restarts", "if", "unless"});
    const std::string name = required(scope, e, "name");
    ProcessSpec* process = nullptr;
    for (auto& p : graph_.processes) {
      if (p.name == name) process = &p;
    }
    if (process != nullptr && declared_in_.at(name) == scope.instance) {
      scope.error(e, "process '" + name + "' is declared twice (first at " + process->where.str() +
                         "); an included file may add components to a process, one file may not");
      return;
    }
    const bool first = process == nullptr;
    if (first) {
      process = &graph_.processes.emplace_back();
      process->name = name;
      process->where = scope.at(e);
    }
    declared_in_[name] = scope.instance;
    read_restart(scope, e, *process, first);
    for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
      if (std::string_view(c->Name()) != "component") {
        scope.error(c, std::string("unknown element <") + c->Name() +
                           "> in <process>; valid elements: component");
        continue;
      }
      if (!enabled(scope, c)) continue;
      read_component(scope, c, *process);
    }
  }

  // restart, restart_backoff_ms, max_restarts: set where the process is first declared (an included
  // file adding components to it may not change how it is supervised).
  void read_restart(FileScope& scope, const tinyxml2::XMLElement* e, ProcessSpec& process, bool first) {
    const auto policy = optional(scope, e, "restart");
    const auto backoff = optional(scope, e, "restart_backoff_ms");
    const auto max = optional(scope, e, "max_restarts");
    if (!policy && !backoff && !max) return;
    if (!first) {
      scope.error(e, "process '" + process.name + "': restart attributes belong where the process is first declared (" +
                         process.where.str() + ")");
      return;
    }
    RestartSpec& r = process.restart;
    r.where = scope.at(e);
    if (policy) {
      if (*policy == "never") r.policy = RestartPolicy::kNever;
      else if (*policy == "on-failure") r.policy = RestartPolicy::kOnFailure;
      else if (*policy == "always") r.policy = RestartPolicy::kAlways;
      else scope.error(e, "process '" + process.name + "': restart = '" + *policy + "' is not one of: never, on-failure, always");
    }
    if (backoff) r.backoff_ms = parse_int(scope, e, "process '" + process.name + "': restart_backoff_ms", *backoff, 1, 600000).value_or(r.backoff_ms);
    if (max) r.max_restarts = parse_int(scope, e, "process '" + process.name + "': max_restarts", *max, 0, 1000000).value_or(r.max_restarts);
  }

  // A whole decimal integer in [lo, hi], or an error naming `what` and the valid range.
  static std::optional<int> parse_int(FileScope& scope, const tinyxml2::XMLElement* e, const std::string& what,
                                      const std::string& text, int lo, int hi) {
    long long v = 0;
    const char* end = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(text.data(), end, v);
    if (text.empty() || ec != std::errc() || ptr != end || v < lo || v > hi) {
      scope.error(e, what + " = '" + text + "' is not an integer in [" + std::to_string(lo) + ", " +
                         std::to_string(hi) + "]");
      return std::nullopt;
    }
    return static_cast<int>(v);
  }

  void read_component(FileScope& scope, const tinyxml2::XMLElement* e, ProcessSpec& process) {
    check_attributes(scope, e, {"name", "plugin", "restart_after_errors", "nice", "if", "unless"});
    ComponentSpec spec;
    spec.name = required(scope, e, "name");
    spec.plugin = required(scope, e, "plugin");
    spec.where = scope.at(e);
    if (auto n = optional(scope, e, "restart_after_errors")) {
      spec.restart_after_errors =
          parse_int(scope, e, "component '" + spec.name + "': restart_after_errors", *n, 0, 1000000).value_or(0);
    }
    if (auto n = optional(scope, e, "nice")) {
      spec.nice =
          parse_int(scope, e, "component '" + spec.name + "': nice", *n, -20, 19).value_or(0);
    }
    if (auto it = component_at_.find(spec.name); it != component_at_.end() && !spec.name.empty()) {
      scope.error(e, "component name '" + spec.name + "' is already used at " + it->second.str() +
                         "; names are unique in a graph");
      return;
    }
    component_at_[spec.name] = spec.where;
    std::set<std::string> seen_params, seen_inputs, seen_outputs;
    for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
      const std::string_view tag = c->Name();
      if (!enabled(scope, c)) continue;
      if (tag == "param") {
        check_attributes(scope, c, {"name", "value", "if", "unless"});
        ParamBinding p{required(scope, c, "name"), required(scope, c, "value"), scope.at(c)};
        if (!seen_params.insert(p.name).second) {
          scope.error(c, "component '" + spec.name + "': parameter '" + p.name + "' is set twice");
          continue;
        }
        spec.params.push_back(std::move(p));
      } else if (tag == "input" || tag == "output") {
        const bool input = tag == "input";
        if (input) {
          check_attributes(scope, c, {"port", "topic", "qos", "external", "if", "unless"});
        } else {
          check_attributes(scope, c, {"port", "topic", "qos", "if", "unless"});
        }
        PortBinding b;
        b.port = required(scope, c, "port");
        b.topic = required(scope, c, "topic");
        b.qos = optional(scope, c, "qos").value_or("");
        b.where = scope.at(c);
        if (input) {
          auto ext = optional(scope, c, "external").value_or("false");
          auto flag = parse_bool(ext);
          if (!flag) scope.error(c, "external = '" + ext + "' is not a boolean (true or false)");
          b.external = flag.value_or(false);
        }
        if (!(input ? seen_inputs : seen_outputs).insert(b.port).second) {
          scope.error(c, "component '" + spec.name + "': " + std::string(tag) + " port '" + b.port +
                             "' is bound twice");
          continue;
        }
        (input ? spec.inputs : spec.outputs).push_back(std::move(b));
      } else {
        scope.error(c, "unknown element <" + std::string(tag) +
                           "> in <component>; valid elements: input, output, param");
      }
    }
    process.components.push_back(std::move(spec));
  }

  static std::optional<bool> parse_bool(const std::string& s) {
    if (s == "true" || s == "1") return true;
    if (s == "false" || s == "0") return false;
    return std::nullopt;
  }

  // "true"/"false"/"1"/"0", or a comparison "A==B" / "A!=B" of the substituted text.
  static std::optional<bool> parse_condition(const std::string& s) {
    if (auto eq = s.find("=="); eq != std::string::npos) return s.substr(0, eq) == s.substr(eq + 2);
    if (auto ne = s.find("!="); ne != std::string::npos) return s.substr(0, ne) != s.substr(ne + 2);
    return parse_bool(s);
  }

  // if="..." / unless="..." keep or drop an element.
  bool enabled(FileScope& scope, const tinyxml2::XMLElement* e) {
    bool keep = true;
    for (const char* attr : {"if", "unless"}) {
      if (auto v = optional(scope, e, attr)) {
        auto b = parse_condition(*v);
        if (!b) {
          scope.error(e, std::string(attr) + " = '" + *v +
                             "' is not a condition (true, false, A==B or A!=B)");
          return false;
        }
        keep = keep && (std::string_view(attr) == "if" ? *b : !*b);
      }
    }
    return keep;
  }

  static void check_attributes(FileScope& scope, const tinyxml2::XMLElement* e,
                               const std::vector<std::string>& valid) {
    for (auto* a = e->FirstAttribute(); a; a = a->Next()) {
      if (std::find(valid.begin(), valid.end(), a->Name()) == valid.end()) {
        scope.error(e, std::string("unknown attribute '") + a->Name() + "' on <" + e->Name() +
                           ">; valid attributes: " + join(valid));
      }
    }
  }

  std::string required(FileScope& scope, const tinyxml2::XMLElement* e, const char* attr) {
    auto v = optional(scope, e, attr);
    if (!v) {
      scope.error(e, std::string("<") + e->Name() + "> needs a '" + attr + "' attribute");
      return {};
    }
    return *v;
  }

  // The attribute's value after $(arg name) and $(dir) substitution.
  std::optional<std::string> optional(FileScope& scope, const tinyxml2::XMLElement* e, const char* attr) {
    const char* raw = e->Attribute(attr);
    if (raw == nullptr) return std::nullopt;
    std::string in(raw), out;
    std::size_t i = 0;
    while (i < in.size()) {
      const std::size_t open = in.find("$(", i);
      if (open == std::string::npos) {
        out += in.substr(i);
        break;
      }
      out += in.substr(i, open - i);
      const std::size_t close = in.find(')', open);
      if (close == std::string::npos) {
        scope.error(e, std::string("attribute '") + attr + "': unterminated '$(' in '" + in + "'");
        return out;
      }
      const std::string expr = in.substr(open + 2, close - open - 2);
      if (expr == "dir") {
        out += fs::absolute(fs::path(scope.file)).parent_path().string();
      } else if (expr.rfind("arg ", 0) == 0) {
        const std::string name = expr.substr(4);
        if (auto it = scope.args.find(name); it != scope.args.end()) {
          out += it->second;
        } else {
          std::vector<std::string> names;
          for (const auto& [k, v] : scope.args) names.push_back(k);
          scope.error(e, std::string("attribute '") + attr + "': unknown arg '" + name + "'" +
                             (names.empty() ? "; this file declares no args"
                                            : "; declared args: " + join(names)));
        }
      } else {
        scope.error(e, std::string("attribute '") + attr + "': unknown substitution '$(" + expr +
                           ")'; valid: $(arg NAME), $(dir)");
      }
      i = close + 1;
    }
    return out;
  }

  GraphSpec& graph_;
  std::vector<Diagnostic>& diagnostics_;
  std::vector<ArgSpec> declared_args_;
  std::vector<std::string> stack_;
  std::map<std::string, SourceLocation> component_at_;
  std::map<std::string, int> declared_in_;  // process name -> file instance that last declared it
  int instances_ = 0;
};

}  // namespace

bool parse_discovery_servers(const std::string& text, std::vector<DiscoveryServer>& out,
                             std::string& error) {
  out.clear();
  const std::string valid = "; expected IP:PORT[;IP:PORT...], e.g. 127.0.0.1:11811";
  if (text.empty()) {
    error = "is empty" + valid;
    return false;
  }
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(';', start), text.size());
    const std::string item = text.substr(start, end - start);
    const std::string quoted = "'" + item + "'";
    const auto colon = item.rfind(':');
    if (colon == std::string::npos) {
      error = quoted + " has no port" + valid;
      return false;
    }
    const std::string ip = item.substr(0, colon), port = item.substr(colon + 1);
    int parts = 0;
    bool ip_ok = true;
    std::size_t p = 0;
    while (ip_ok && p <= ip.size()) {
      const std::size_t dot = std::min(ip.find('.', p), ip.size());
      const std::string octet = ip.substr(p, dot - p);
      ip_ok = !octet.empty() && octet.size() <= 3 &&
              std::all_of(octet.begin(), octet.end(), [](char c) { return c >= '0' && c <= '9'; }) &&
              std::stoi(octet) <= 255;
      ++parts;
      p = dot + 1;
    }
    if (!ip_ok || parts != 4) {
      error = quoted + ": '" + ip + "' is not an IPv4 address (four numbers 0-255 joined by '.')" + valid;
      return false;
    }
    const bool port_digits = !port.empty() && port.size() <= 5 &&
                             std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; });
    const int port_number = port_digits ? std::stoi(port) : 0;
    if (port_number < 1 || port_number > 65535) {
      error = quoted + ": port '" + port + "' is not a number in [1, 65535]" + valid;
      return false;
    }
    out.push_back({ip, port_number, static_cast<int>(out.size())});
    if (end == text.size()) break;
    start = end + 1;
  }
  return true;
}

std::string namespace_error(const std::string& ns) {
  const std::string valid =
      "; valid: segments of letters, digits and '_' (not starting with a digit) joined by '/', "
      "e.g. head2 or lab/head2";
  if (ns.empty()) return {};
  constexpr std::size_t kMaxLength = 100;  // DDS topic names stay well inside Fast DDS's 255
  if (ns.size() > kMaxLength) {
    return "'" + ns + "' is longer than " + std::to_string(kMaxLength) + " characters";
  }
  std::size_t start = 0;
  while (start <= ns.size()) {
    const std::size_t end = std::min(ns.find('/', start), ns.size());
    const std::string segment = ns.substr(start, end - start);
    if (segment.empty()) return "'" + ns + "' has an empty segment (a leading, trailing or double '/')" + valid;
    if (segment[0] >= '0' && segment[0] <= '9') {
      return "'" + ns + "': segment '" + segment + "' starts with a digit" + valid;
    }
    for (char c : segment) {
      const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
      if (!ok) return "'" + ns + "' contains '" + std::string(1, c) + "'" + valid;
    }
    if (end == ns.size()) break;
    start = end + 1;
  }
  return {};
}

const char* to_string(RestartPolicy policy) {
  switch (policy) {
    case RestartPolicy::kOnFailure:
      return "on-failure";
    case RestartPolicy::kAlways:
      return "always";
    case RestartPolicy::kNever:
      break;
  }
  return "never";
}

const ProcessSpec* GraphSpec::find_process(const std::string& name) const {
  for (const auto& p : processes) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

GraphSpec read_graph(const std::string& file, const std::map<std::string, std::string>& args,
                     std::vector<Diagnostic>& diagnostics) {
  GraphSpec graph;
  graph.file = file;
  Reader(graph, diagnostics).read_top(file, args);
  return graph;
}

}  // namespace fovea
