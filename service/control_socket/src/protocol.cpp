#include "protocol.hpp"

#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <utility>

namespace ebike::assistd::detail {
namespace {

using nlohmann::json;

struct CommandSpec {
  std::string_view name;
  Command command;
  // Fields the command accepts besides "id" and "cmd"; anything else is refused so that a typo
  // ("param" for "params") is an error rather than a silently ignored argument.
  std::array<std::string_view, 2> fields;
};

constexpr std::array<CommandSpec, 10> kCommands{{
    {"status", Command::status, {}},
    {"list_plugins", Command::list_plugins, {}},
    {"load", Command::load, {"file", {}}},
    {"switch", Command::switch_strategy, {"strategy", "params"}},
    {"set_param", Command::set_param, {"name", "value"}},
    {"set_assist_level", Command::set_assist_level, {"level", {}}},
    {"reset_fault", Command::reset_fault, {}},
    {"subscribe", Command::subscribe, {"decimate", "max_rate_hz"}},
    {"unsubscribe", Command::unsubscribe, {}},
    {"shutdown", Command::shutdown, {}},
}};

std::string command_list() {
  std::string out;
  for (const CommandSpec& spec : kCommands) {
    if (!out.empty()) out += ", ";
    out += spec.name;
  }
  return out;
}

// Nesting depth outside strings; stops counting once past the limit.
bool nesting_within(std::string_view line, std::size_t limit) {
  std::size_t depth = 0;
  bool in_string = false;
  bool escaped = false;
  for (const char c : line) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > limit) return false;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return true;
}

std::string in_quotes(std::string_view s) {
  // Built with append(): GCC 12 raises a false -Wrestrict on "\"" + std::string at -O3.
  std::string quoted;
  quoted.reserve(s.size() + 2);
  quoted.push_back('"');
  quoted.append(s);
  quoted.push_back('"');
  return quoted;
}

class FieldError : public std::exception {
 public:
  explicit FieldError(std::string message) : message_(std::move(message)) {}
  [[nodiscard]] const char* what() const noexcept override { return message_.c_str(); }

 private:
  std::string message_;
};

// Argument readers: each throws FieldError naming the command and the field.
const json& required(const json& request, std::string_view cmd, const char* field) {
  const auto it = request.find(field);
  if (it == request.end()) {
    throw FieldError(std::string(cmd) + ": missing field " + in_quotes(field));
  }
  return *it;
}

[[noreturn]] void wrong_type(std::string_view cmd, const char* field, const char* expected,
                             const json& got) {
  throw FieldError(std::string(cmd) + ": field " + in_quotes(field) + " must be " + expected +
                   ", got " + got.type_name());
}

std::string read_name(const json& request, std::string_view cmd, const char* field) {
  const json& v = required(request, cmd, field);
  if (!v.is_string()) wrong_type(cmd, field, "a string", v);
  std::string s = v.get<std::string>();
  if (s.empty()) throw FieldError(std::string(cmd) + ": field " + in_quotes(field) + " is empty");
  if (s.find('\0') != std::string::npos) {
    throw FieldError(std::string(cmd) + ": field " + in_quotes(field) + " contains a NUL byte");
  }
  return s;
}

double read_number(std::string_view cmd, const char* field, const json& v) {
  if (!v.is_number()) wrong_type(cmd, field, "a number", v);
  const double d = v.get<double>();
  if (!std::isfinite(d)) {
    throw FieldError(std::string(cmd) + ": field " + in_quotes(field) + " must be finite");
  }
  return d;
}

std::int64_t read_integer(std::string_view cmd, const char* field, const json& v, std::int64_t min,
                          std::int64_t max) {
  if (!v.is_number_integer()) wrong_type(cmd, field, "an integer", v);  // unsigned included
  const bool fits =
      v.is_number_unsigned()
          ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(max) &&
                (min <= 0 || v.get<std::uint64_t>() >= static_cast<std::uint64_t>(min))
          : v.get<std::int64_t>() >= min && v.get<std::int64_t>() <= max;
  if (!fits) {
    throw FieldError(std::string(cmd) + ": field " + in_quotes(field) + " must be in [" +
                     std::to_string(min) + ", " + std::to_string(max) + "]");
  }
  return v.get<std::int64_t>();
}

void read_arguments(const json& request, std::string_view cmd, Request& out) {
  switch (out.command) {
    case Command::status:
    case Command::list_plugins:
    case Command::reset_fault:
    case Command::unsubscribe:
    case Command::shutdown:
      break;
    case Command::load: {
      out.name = read_name(request, cmd, "file");
      // A file name inside the daemon's plugin directory, not a path: loading a library is
      // running code as the daemon, so the protocol refuses to name one elsewhere (the daemon
      // checks again).
      if (out.name.find('/') != std::string::npos || out.name == "." || out.name == "..") {
        throw FieldError(
            "load: field \"file\" must be a file name in the plugin directory, not "
            "a path");
      }
      break;
    }
    case Command::switch_strategy: {
      out.name = read_name(request, cmd, "strategy");
      if (const auto it = request.find("params"); it != request.end()) {
        if (!it->is_object()) wrong_type(cmd, "params", "an object of numbers", *it);
        for (const auto& [key, value] : it->items()) {
          if (key.empty()) throw FieldError("switch: field \"params\" has an empty name");
          const std::string field = "params." + key;
          out.params[key] = read_number(cmd, field.c_str(), value);
        }
      }
      break;
    }
    case Command::set_param:
      out.name = read_name(request, cmd, "name");
      out.value = read_number(cmd, "value", required(request, cmd, "value"));
      break;
    case Command::set_assist_level:
      out.level = static_cast<int>(read_integer(cmd, "level", required(request, cmd, "level"),
                                                std::numeric_limits<int>::min(),
                                                std::numeric_limits<int>::max()));
      break;
    case Command::subscribe:
      if (const auto it = request.find("decimate"); it != request.end()) {
        out.subscribe.decimate =
            static_cast<std::uint64_t>(read_integer(cmd, "decimate", *it, 1, 1'000'000));
      }
      if (const auto it = request.find("max_rate_hz"); it != request.end()) {
        out.subscribe.max_rate_hz = read_number(cmd, "max_rate_hz", *it);
        if (out.subscribe.max_rate_hz <= 0.0) {
          throw FieldError("subscribe: field \"max_rate_hz\" must be positive");
        }
      }
      break;
  }
}

}  // namespace

std::string dump_line(const json& value) {
  return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

ParseOutcome parse_request(std::string_view line) {
  ParseOutcome outcome;
  if (!nesting_within(line, kMaxNesting)) {
    outcome.error = "request nests deeper than " + std::to_string(kMaxNesting) + " levels";
    return outcome;
  }
  json request;
  try {
    request = json::parse(line);
  } catch (const json::parse_error& e) {
    outcome.error = std::string("malformed JSON: ") + e.what();
    return outcome;
  }
  if (!request.is_object()) {
    outcome.error = std::string("request must be a JSON object, got ") + request.type_name();
    return outcome;
  }
  if (const auto it = request.find("id"); it != request.end()) outcome.id = *it;

  const auto cmd_it = request.find("cmd");
  if (cmd_it == request.end()) {
    outcome.error = "missing field \"cmd\" (one of: " + command_list() + ")";
    return outcome;
  }
  if (!cmd_it->is_string()) {
    outcome.error = std::string("field \"cmd\" must be a string, got ") + cmd_it->type_name();
    return outcome;
  }
  const std::string cmd = cmd_it->get<std::string>();
  const CommandSpec* spec = nullptr;
  for (const CommandSpec& s : kCommands) {
    if (s.name == cmd) spec = &s;
  }
  if (spec == nullptr) {
    outcome.error = "unknown cmd " + in_quotes(cmd) + " (one of: " + command_list() + ")";
    return outcome;
  }
  for (const auto& [key, value] : request.items()) {
    if (key == "id" || key == "cmd") continue;
    bool known = false;
    for (const std::string_view f : spec->fields) known = known || (!f.empty() && f == key);
    if (!known) {
      outcome.error = cmd + ": unknown field " + in_quotes(key);
      return outcome;
    }
  }

  Request parsed;
  parsed.id = outcome.id;
  parsed.command = spec->command;
  try {
    read_arguments(request, cmd, parsed);
  } catch (const FieldError& e) {
    outcome.error = e.what();
    return outcome;
  } catch (const json::exception& e) {
    outcome.error = cmd + ": " + e.what();
    return outcome;
  }
  outcome.request = std::move(parsed);
  return outcome;
}

ControlReply dispatch(const Request& request, ControlHandler& handler) {
  try {
    switch (request.command) {
      case Command::status:
        return handler.status();
      case Command::list_plugins:
        return handler.list_plugins();
      case Command::load:
        return handler.load_plugin(request.name);
      case Command::switch_strategy:
        return handler.switch_strategy(request.name, request.params);
      case Command::set_param:
        return handler.set_param(request.name, request.value);
      case Command::set_assist_level:
        return handler.set_assist_level(request.level);
      case Command::reset_fault:
        return handler.reset_fault();
      case Command::shutdown:
        return handler.shutdown();
      case Command::subscribe:
      case Command::unsubscribe:
        break;
    }
  } catch (const std::exception& e) {
    return ControlReply::failure(std::string("internal error: ") + e.what());
  } catch (...) {
    return ControlReply::failure("internal error: unknown exception");
  }
  return ControlReply::failure("internal error: command not dispatched to the handler");
}

std::string encode_reply(const json& id, const ControlReply& reply) {
  if (!reply.ok) {
    return encode_error(id, reply.error.empty() ? std::string_view("failed (no reason given)")
                                                : std::string_view(reply.error));
  }
  json line = json::object();
  line["id"] = id;
  line["ok"] = true;
  line["result"] = reply.result;
  return dump_line(line) + '\n';
}

std::string encode_error(const json& id, std::string_view error) {
  json line = json::object();
  line["id"] = id;
  line["ok"] = false;
  line["error"] = std::string(error);
  return dump_line(line) + '\n';
}

}  // namespace ebike::assistd::detail
