// How error messages are worded: ErrorValue and BoundedMessage, how a client-supplied value appears
// inside one, and FieldNamedBy, which reads back the field a message names.
//
// Messages name the field first: "<field>: <what is wrong>" ("candidates.shape[1]: 7 raw steps, not a
// multiple of frameskip 5"), the field as a path into the request (proto field names, indices in
// brackets) or the header that was wrong ("X-Deadline-Ms: ...").
// Error messages name the field and the problem; they echo what the client sent only in a bounded,
// printable form: a long value would make the message itself the problem (gRPC clients refuse status
// details over their metadata limit, 8 KB by default, and report RESOURCE_EXHAUSTED instead), and
// bytes that are not printable UTF-8 would make the message unreadable or invalid.
#ifndef SPARSEPLAN_SERVER_ERROR_TEXT_H_
#define SPARSEPLAN_SERVER_ERROR_TEXT_H_

#include <cstddef>
#include <string>
#include <string_view>

namespace sparseplan::server {

inline constexpr size_t kMaxEchoedBytes = 64;

// 'value' in single quotes with bytes outside printable ASCII written as \xNN; longer values are cut
// to their first kMaxEchoedBytes bytes and followed by "... (N bytes)".
std::string ErrorValue(std::string_view value);

inline constexpr size_t kMaxQuotedMessageBytes = 256;

// A library's error message that may quote client input (protobuf's JSON parser names the unknown key
// or the bad value in full): bytes outside printable ASCII written as \xNN, cut to its first
// kMaxQuotedMessageBytes bytes and followed by "... (N bytes)". No quotes added.
std::string BoundedMessage(std::string_view message);

// A message split into the field it names and what it says is wrong with it.
struct FieldAndProblem {
  std::string_view field;    // "" when the message names no field
  std::string_view problem;  // the text after "<field>: "; "" when no field
};

// The field `message` names: the text before its first ": " when that is a field path (a letter, then
// letters, digits and `_ . - [ ]`: no spaces, quotes or slashes), as the messages above are written.
// Views into `message`.
FieldAndProblem FieldNamedBy(std::string_view message);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_ERROR_TEXT_H_
