// volume.labels resolved (frame_setup.h LabelSetup). Private to the scene module.
#pragma once

#include "penumbra/scene/frame_setup.h"

namespace penumbra::scene {

// The label setup of `map` with the scene's (finished) transfer function `tf`; make_frame_setup
// documents the checks.
Result<LabelSetup> make_label_setup(const protocol::LabelMap& map, const TransferFunctionSetup& tf,
                                    const formats::Volume& volume,
                                    std::shared_ptr<const formats::Volume> labels);

}  // namespace penumbra::scene
