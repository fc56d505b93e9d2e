#include "fovea/validate.hpp"

#include <tinyxml2.h>

#include <algorithm>

namespace fovea {
namespace {

template <class Range>
std::string join_names(const Range& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out.empty() ? "(none)" : out;
}

std::vector<std::string> port_names(const std::vector<PortSpec>& ports) {
  std::vector<std::string> out;
  for (const auto& p : ports) out.push_back(p.name);
  return out;
}

void collect_profiles(const tinyxml2::XMLElement* e, QosCatalog& catalog) {
  for (; e; e = e->NextSiblingElement()) {
    const std::string_view tag = e->Name();
    if (const char* name = e->Attribute("profile_name")) {
      if (tag == "participant") catalog.participant.insert(name);
      if (tag == "data_writer" || tag == "publisher") catalog.data_writer.insert(name);
      if (tag == "data_reader" || tag == "subscriber") catalog.data_reader.insert(name);
      if (tag == "topic") catalog.topic.insert(name);
    }
    collect_profiles(e->FirstChildElement(), catalog);
  }
}

struct TopicUse {
  std::string type;
  SourceLocation where;
  std::string who;
};

}  // namespace

QosCatalog read_qos_catalog(const std::string& file, std::vector<Diagnostic>& diagnostics) {
  QosCatalog catalog;
  if (file.empty()) return catalog;
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(file.c_str()) != tinyxml2::XML_SUCCESS) {
    diagnostics.push_back({{file, doc.ErrorLineNum()}, std::string("XML syntax error in DDS profiles: ") +
                                                           (doc.ErrorStr() ? doc.ErrorStr() : "")});
    return catalog;
  }
  collect_profiles(doc.RootElement(), catalog);
  return catalog;
}

std::vector<ResolvedComponent> validate_graph(const GraphSpec& graph, const PluginRegistry& plugins,
                                              const QosCatalog& qos, const std::string& process,
                                              std::vector<Diagnostic>& diagnostics) {
  std::vector<ResolvedComponent> resolved;
  if (!process.empty() && graph.find_process(process) == nullptr) {
    std::vector<std::string> names;
    for (const auto& p : graph.processes) names.push_back(p.name);
    diagnostics.push_back({{graph.file, 0}, "--process '" + process + "' is not in graph '" + graph.name +
                                                "'; its processes: " + join_names(names)});
  }
  if (!graph.dds.participant_profile.empty() &&
      !qos.participant.contains(graph.dds.participant_profile)) {
    diagnostics.push_back({graph.dds.where, "<dds> participant profile '" + graph.dds.participant_profile +
                                                "' is not in " + graph.dds.profiles_file +
                                                "; participant profiles: " + join_names(qos.participant)});
  }

  std::map<std::string, TopicUse> topic_type;          // first binding of each topic
  std::map<std::string, std::vector<std::string>> writers;  // topic -> "component.port"
  struct PendingInput {
    std::string topic, who;
    SourceLocation where;
  };
  std::vector<PendingInput> inputs_to_check;

  auto bind_topic = [&](const std::string& topic, const std::string& type, const SourceLocation& where,
                        const std::string& who) {
    auto [it, inserted] = topic_type.try_emplace(topic, TopicUse{type, where, who});
    if (!inserted && it->second.type != type) {
      diagnostics.push_back({where, who + " binds topic '" + topic + "' as " + type + ", but " + it->second.who +
                                        " at " + it->second.where.str() + " binds it as " + it->second.type +
                                        "; one topic carries one type"});
    }
  };
  auto check_qos = [&](const PortBinding& b, const std::set<std::string>& valid, const char* kind,
                       const std::string& who) {
    if (b.qos.empty() || valid.contains(b.qos)) return;
    diagnostics.push_back({b.where, who + ": QoS profile '" + b.qos + "' is not a " + kind + " profile" +
                                        (graph.dds.profiles_file.empty()
                                             ? std::string(" (the graph names no <dds profiles=...> file)")
                                             : " in " + graph.dds.profiles_file + "; " + kind +
                                                   " profiles: " + join_names(valid))});
  };

  for (const auto& proc : graph.processes) {
    for (const auto& c : proc.components) {
      const Plugin* plugin = plugins.find(c.plugin);
      if (plugin == nullptr) {
        diagnostics.push_back({c.where, "component '" + c.name + "': unknown plug-in '" + c.plugin +
                                            "'; valid plug-ins: " + join_names(plugins.names())});
        continue;
      }
      const Declaration& decl = plugin->declaration;
      ResolvedComponent rc;
      rc.process = proc.name;
      rc.name = c.name;
      rc.plugin = plugin;
      rc.where = c.where;
      rc.restart_after_errors = c.restart_after_errors;
      rc.nice = c.nice;
      const std::string who = "component '" + c.name + "'";

      // Parameters: every binding names a declared parameter with a valid value; every declared
      // parameter without a default is bound.
      for (const auto& b : c.params) {
        const ParamSpec* spec = decl.find_param(b.name);
        if (spec == nullptr) {
          std::vector<std::string> names;
          for (const auto& p : decl.params()) names.push_back(p.name);
          diagnostics.push_back({b.where, who + ": unknown parameter '" + b.name + "' for plug-in '" + c.plugin +
                                              "'; valid parameters: " + join_names(names)});
          continue;
        }
        std::string error;
        if (auto value = spec->parse(b.value, error)) {
          rc.params[b.name] = *value;
        } else {
          diagnostics.push_back({b.where, who + ": parameter '" + b.name + "' " + error});
        }
      }
      for (const auto& spec : decl.params()) {
        if (rc.params.contains(spec.name)) continue;
        const bool bound = std::any_of(c.params.begin(), c.params.end(),
                                       [&](const ParamBinding& b) { return b.name == spec.name; });
        if (bound) continue;  // bound but invalid: already reported
        if (spec.default_value) {
          rc.params[spec.name] = *spec.default_value;
        } else {
          diagnostics.push_back({c.where, who + ": missing parameter '" + spec.name + "' (" +
                                              std::string(to_string(spec.type)) + ", " + spec.doc +
                                              "); plug-in '" + c.plugin + "' has no default for it"});
        }
      }
      if (decl.rate_param()) {
        if (auto it = rc.params.find(*decl.rate_param()); it != rc.params.end()) {
          rc.rate_hz = std::get<double>(it->second);
          if (!(rc.rate_hz >= 0)) {
            diagnostics.push_back({c.where, who + ": rate parameter '" + *decl.rate_param() + "' must be >= 0"});
          }
        }
      }

      // Ports.
      for (std::size_t i = 0; i < decl.inputs().size(); ++i) {
        rc.inputs.push_back({&decl.inputs()[i], static_cast<int>(i), {}, {}});
      }
      for (std::size_t i = 0; i < decl.outputs().size(); ++i) {
        rc.outputs.push_back({&decl.outputs()[i], static_cast<int>(i), {}, {}});
      }
      for (const auto& b : c.inputs) {
        const PortSpec* spec = decl.find_input(b.port);
        if (spec == nullptr) {
          diagnostics.push_back({b.where, who + ": plug-in '" + c.plugin + "' has no input port '" + b.port +
                                              "'; valid input ports: " + join_names(port_names(decl.inputs()))});
          continue;
        }
        if (spec->type_name == msg::MessageTraits<msg::HeadGroundTruth>::name && !decl.is_evaluation_only()) {
          diagnostics.push_back({b.where, who + ": plug-in '" + c.plugin + "' reads ground truth (" + spec->type_name +
                                              ") but is not an evaluation component; controllers see images and "
                                              "joint states only"});
        }
        auto& port = rc.inputs[static_cast<std::size_t>(spec - decl.inputs().data())];
        port.topic = graph.resolve_topic(b.topic);
        port.qos = b.qos;
        bind_topic(b.topic, spec->type_name, b.where, who + " input '" + b.port + "'");
        check_qos(b, qos.data_reader, "data_reader", who);
        if (!b.external) inputs_to_check.push_back({b.topic, who + " input '" + b.port + "'", b.where});
      }
      for (const auto& b : c.outputs) {
        const PortSpec* spec = decl.find_output(b.port);
        if (spec == nullptr) {
          diagnostics.push_back({b.where, who + ": plug-in '" + c.plugin + "' has no output port '" + b.port +
                                              "'; valid output ports: " + join_names(port_names(decl.outputs()))});
          continue;
        }
        auto& port = rc.outputs[static_cast<std::size_t>(spec - decl.outputs().data())];
        port.topic = graph.resolve_topic(b.topic);
        port.qos = b.qos;
        bind_topic(b.topic, spec->type_name, b.where, who + " output '" + b.port + "'");
        check_qos(b, qos.data_writer, "data_writer", who);
        writers[b.topic].push_back(c.name + "." + b.port);
      }
      if (process.empty() || proc.name == process) resolved.push_back(std::move(rc));
    }
  }

  for (const auto& in : inputs_to_check) {
    if (writers.contains(in.topic)) continue;
    std::vector<std::string> written;
    for (const auto& [topic, who] : writers) written.push_back(topic);
    diagnostics.push_back({in.where, in.who + " reads topic '" + in.topic +
                                         "', which nothing in the graph writes; topics written: " +
                                         join_names(written) +
                                         ". If it comes from outside the graph, add external=\"true\""});
  }
  return resolved;
}

}  // namespace fovea
