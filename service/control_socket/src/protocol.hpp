// Request parsing and validation, reply encoding: the protocol of docs/control-protocol.md
// without any socket, so the server thread only moves bytes and keeps subscriber state.
//
// Conventions
// - Nothing here throws to the caller: every malformed input becomes an error string that names
//   the command, the field and what was expected.
// - Encoded lines end with '\n'. Strings that are not valid UTF-8 (echoed ids, parser messages
//   quoting the input) are encoded with U+FFFD replacements rather than failing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "ebike/assistd/control.hpp"

namespace ebike::assistd::detail {

enum class Command {
  status,
  list_plugins,
  load,
  switch_strategy,
  set_param,
  set_assist_level,
  reset_fault,
  subscribe,
  unsubscribe,
  shutdown,
};

struct SubscribeOptions {
  std::uint64_t decimate = 1;  // send every Nth record
  double max_rate_hz = 0.0;    // 0: no rate limit
};

struct Request {
  nlohmann::json id;  // null when the request had none
  Command command = Command::status;
  std::string name;  // load: file; switch: strategy; set_param: parameter name
  std::map<std::string, double, std::less<>> params;  // switch
  double value = 0.0;                                 // set_param
  int level = 0;                                      // set_assist_level
  SubscribeOptions subscribe;                         // subscribe
};

struct ParseOutcome {
  std::optional<Request> request;  // set when the line is a valid request
  nlohmann::json id;               // the request's id when one could be read (for the error)
  std::string error;               // set when request is empty
};

// Deeper than this is refused before parsing (the parser and the encoder recurse on nesting).
inline constexpr std::size_t kMaxNesting = 32;

[[nodiscard]] ParseOutcome parse_request(std::string_view line);

// Calls the handler for every command but subscribe/unsubscribe (which the server answers);
// a handler exception becomes an error reply.
[[nodiscard]] ControlReply dispatch(const Request& request, ControlHandler& handler);

[[nodiscard]] std::string encode_reply(const nlohmann::json& id, const ControlReply& reply);
[[nodiscard]] std::string encode_error(const nlohmann::json& id, std::string_view error);
// Any JSON value as one line (with the replacing UTF-8 policy), newline excluded.
[[nodiscard]] std::string dump_line(const nlohmann::json& value);

}  // namespace ebike::assistd::detail
