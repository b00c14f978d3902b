// volume.labels of the scene document (protocol::LabelMap). Private to the protocol module.
#pragma once

#include <optional>

#include "field_reader.h"
#include "penumbra/protocol/scene.h"

namespace penumbra::protocol::detail {

// Reads volume.labels (present) into `out`; the first error, or nothing.
std::optional<Error> read_label_map(const Field& field, const Limits& limits, LabelMap& out);

}  // namespace penumbra::protocol::detail
