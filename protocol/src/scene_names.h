// The document's spelling of each enum value, shared by the reader (scene.cpp) and the writer
// (scene_json.cpp). Private to the protocol module.
#pragma once

#include <string_view>

#include "penumbra/protocol/scene.h"

namespace penumbra::protocol::detail {

template <class E>
struct EnumName {
  std::string_view name;
  E value;
  bool alias = false;  // accepted on input, never written or listed
};

inline constexpr EnumName<Falloff> kFalloffs[] = {{"inverse_square", Falloff::inverse_square},
                                                  {"none", Falloff::none}};
inline constexpr EnumName<Projection> kProjections[] = {{"perspective", Projection::perspective},
                                                        {"orthographic", Projection::orthographic}};
inline constexpr EnumName<PhaseModel> kPhaseModels[] = {
    {"isotropic", PhaseModel::isotropic}, {"hg", PhaseModel::hg}, {"mie", PhaseModel::mie}};
inline constexpr EnumName<Normalization> kNormalizations[] = {
    {"renormalized", Normalization::renormalized}, {"normalized", Normalization::normalized}};
inline constexpr EnumName<GSource> kGSources[] = {{"constant", GSource::constant},
                                                  {"transfer_function", GSource::transfer_function},
                                                  {"one_minus_alpha", GSource::one_minus_alpha}};
inline constexpr EnumName<ImageFormat> kImageFormats[] = {{"png", ImageFormat::png},
                                                          {"exr", ImageFormat::exr},
                                                          {"jpeg", ImageFormat::jpeg},
                                                          {"jpg", ImageFormat::jpeg, true}};
inline constexpr EnumName<DropletDistribution> kDistributions[] = {
    {"mono", DropletDistribution::mono},
    {"lognormal", DropletDistribution::lognormal},
    {"gamma", DropletDistribution::gamma},
    {"monodisperse", DropletDistribution::mono, true}};
// Not spelled in documents (the source is the key present: preset, table or radius_um); for
// reports and messages.
inline constexpr EnumName<MieSource> kMieSources[] = {{"preset", MieSource::preset},
                                                      {"table", MieSource::table},
                                                      {"parameters", MieSource::parameters}};
inline constexpr EnumName<ClipSpace> kClipSpaces[] = {{"world", ClipSpace::world},
                                                      {"voxel", ClipSpace::voxel}};
inline constexpr EnumName<ClipShadows> kClipShadows[] = {{"remove", ClipShadows::remove},
                                                         {"keep", ClipShadows::keep}};
inline constexpr EnumName<MieExtinction> kMieExtinctions[] = {
    {"grey", MieExtinction::grey}, {"spectral", MieExtinction::spectral}};
inline constexpr EnumName<Precision> kPrecisions[] = {{"float32", Precision::float32},
                                                      {"float16", Precision::float16}};
inline constexpr EnumName<MultipleScattering> kMultipleScattering[] = {
    {"off", MultipleScattering::off},
    {"on", MultipleScattering::on},
    {"auto", MultipleScattering::automatic}};

}  // namespace penumbra::protocol::detail
