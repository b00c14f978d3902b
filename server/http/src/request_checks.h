// Private to server/http: what server.cpp checks of a request before its body is read (its
// framing and its credentials) and the JSON errors of the requests httplib refuses by itself
// (the JSON bodies' bounds: json_body.h).
//
// httplib 0.11.4 enforces the body limit (set_payload_max_length) only for a Content-Length:
// a chunked body, or one with a Content-Encoding (httplib inflates gzip, deflate and brotli as
// it reads), grows without bound before any handler runs. Such bodies are refused unread, and
// so are requests with more header fields than any client sends (httplib limits each header
// line to 8 KiB, not their number) or a Content-Length that is not one plain number. A POST
// without a Content-Length has no body, as HTTP/1.1 says (httplib would read until the client
// closes, again without a limit).
#pragma once

#include <httplib.h>

#include <cctype>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "penumbra/protocol/result.h"

namespace penumbra::http {

constexpr std::size_t kMaxHeaderFields = 100;        // Apache's LimitRequestFields
constexpr std::size_t kMaxHeaderBytes = 64u << 10;   // all fields together

// "Authorization: Bearer <token>". The scheme is case-insensitive (RFC 7235 2.1) and is
// followed by one or more spaces (RFC 6750 2.1); the token compares exactly, in a time that
// does not depend on where it differs.
inline bool bearer_matches(std::string_view header, std::string_view token) {
  constexpr std::string_view scheme = "bearer";
  if (header.size() <= scheme.size() || header[scheme.size()] != ' ') return false;
  for (std::size_t i = 0; i < scheme.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(header[i])) != scheme[i]) return false;
  std::size_t start = scheme.size();
  while (start < header.size() && header[start] == ' ') ++start;
  const std::string_view got = header.substr(start);
  unsigned diff = got.size() == token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < token.size(); ++i)
    diff |= unsigned(static_cast<unsigned char>(i < got.size() ? got[i] : 0)) ^
            unsigned(static_cast<unsigned char>(token[i]));
  return diff == 0;
}

// A request whose framing the daemon does not take, judged from its headers alone (the body
// is not read yet); nullopt when it is fine. A request without a length is given
// "Content-Length: 0".
inline std::optional<Error> check_framing(const httplib::Request& req) {
  std::size_t fields = 0, bytes = 0;
  for (const auto& [name, value] : req.headers) {
    // httplib files the peer's addresses among the headers.
    if (name == "REMOTE_ADDR" || name == "REMOTE_PORT" || name == "LOCAL_ADDR" ||
        name == "LOCAL_PORT")
      continue;
    ++fields;
    bytes += name.size() + value.size() + 4;  // "name: value\r\n"
  }
  if (fields > kMaxHeaderFields || bytes > kMaxHeaderBytes)
    return Error{"headers_too_large",
                 "the request has " + std::to_string(fields) + " header fields of " +
                     std::to_string(bytes) + " bytes; at most " + std::to_string(kMaxHeaderFields) +
                     " fields and " + std::to_string(kMaxHeaderBytes >> 10) + " KiB are accepted",
                 ""};
  if (req.has_header("Transfer-Encoding"))
    return Error{"length_required",
                 "Transfer-Encoding \"" + req.get_header_value("Transfer-Encoding").substr(0, 40) +
                     "\" is not accepted: send the body with a Content-Length (the body limit, "
                     "--max-body-mib, is checked before a body is read)",
                 "Content-Length"};
  if (req.has_header("Content-Encoding")) {
    std::string encoding = req.get_header_value("Content-Encoding").substr(0, 40);
    for (char& c : encoding) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (encoding != "identity")
      return Error{"unsupported_media_type",
                   "Content-Encoding \"" + encoding +
                       "\" is not accepted: send the body as it is (a .nii.gz or zip file is "
                       "sent as its own bytes, without a Content-Encoding)",
                   "Content-Encoding"};
  }
  const std::size_t lengths = req.get_header_value_count("Content-Length");
  for (std::size_t i = 0; i < lengths; ++i) {
    const std::string value = req.get_header_value("Content-Length", i);
    const bool number = !value.empty() && value.size() <= 20 &&
                        value.find_first_not_of("0123456789") == std::string::npos;
    if (!number)
      return Error{"malformed_request",
                   "Content-Length \"" + value.substr(0, 40) + "\" is not a number of bytes",
                   "Content-Length"};
    if (value != req.get_header_value("Content-Length", 0))
      return Error{
          "malformed_request",
          "the request has " + std::to_string(lengths) + " Content-Length headers that disagree",
          "Content-Length"};
  }
  // Without a Content-Length (and no Transfer-Encoding, refused above) a request has no body
  // (RFC 9112 6.3); httplib would read one until the client closes, without any limit.
  if (lengths == 0 && (req.method == "POST" || req.method == "PUT" || req.method == "PATCH" ||
                       req.method == "DELETE"))
    const_cast<httplib::Request&>(req).headers.emplace("Content-Length", "0");
  return std::nullopt;
}

// A body the daemon answered without reading (a refusal before routing) is still on the
// connection: the answer says "Connection: close" so that a client (or a proxy keeping
// connections to the daemon) does not send another request after it, which would be read
// from the middle of the unread body.
inline void close_if_body_unread(const httplib::Request& req) {
  const bool has_body =
      req.has_header("Transfer-Encoding") ||
      (req.has_header("Content-Length") && req.get_header_value("Content-Length") != "0");
  if (!has_body || !req.body.empty()) return;
  auto& headers = const_cast<httplib::Request&>(req).headers;
  headers.erase("Connection");
  headers.emplace("Connection", "close");
}

// The JSON error for a status httplib answered by itself (no handler ran).
inline Error transport_error(int status, std::size_t max_body_bytes) {
  switch (status) {
    case 400:
      return {"malformed_request",
              "the HTTP request could not be parsed (a malformed request line or header, a "
              "header line longer than 8 KiB, or a body shorter than its Content-Length)",
              ""};
    case 404:
      return {"not_found", "not found", ""};
    case 413:
      return {"body_too_large",
              "the request body is larger than the daemon's limit of " +
                  std::to_string(max_body_bytes >> 20) + " MiB (--max-body-mib)",
              "body"};
    case 414:
      return {"uri_too_long", "the request line is longer than 8192 bytes (path and query)", ""};
    case 415:
      return {"unsupported_media_type", "the body's encoding is not accepted", ""};
    case 416:
      return {"range_not_satisfiable", "the requested Range is not in the response", ""};
    default:
      return {status >= 500 ? "internal" : "http_error",
              "the request failed (HTTP " + std::to_string(status) + ")", ""};
  }
}

}  // namespace penumbra::http
