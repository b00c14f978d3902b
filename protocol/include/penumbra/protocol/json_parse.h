// JSON text from outside the process (request bodies, scene and table files) read into a
// document, every failure an Error, never an exception.
#pragma once

#include <nlohmann/json.hpp>
#include <string_view>

#include "penumbra/protocol/result.h"

namespace penumbra::protocol {

// The document `text` holds, or malformed_json naming what is wrong and where: a syntax error
// or a number beyond a double's range (both with their byte offset), or a key given twice in
// one object (naming the field: nlohmann would keep the last without a word). `what` names
// the text in messages ("the body", "the scene"). Depth and size limits are the caller's.
Result<nlohmann::json> parse_json_text(std::string_view text, std::string_view what);

}  // namespace penumbra::protocol
