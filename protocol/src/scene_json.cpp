// The canonical document of a scene (to_json) and the spelling of each enum value.
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <span>
#include <string_view>

#include "penumbra/protocol/scene.h"
#include "scene_names.h"

namespace penumbra::protocol {
namespace {

using detail::EnumName;
using detail::kClipShadows;
using detail::kClipSpaces;
using detail::kDistributions;
using detail::kFalloffs;
using detail::kGSources;
using detail::kImageFormats;
using detail::kMieExtinctions;
using detail::kMieSources;
using detail::kMultipleScattering;
using detail::kNormalizations;
using detail::kPhaseModels;
using detail::kPrecisions;
using detail::kProjections;
using nlohmann::json;

template <class E>
std::string_view name_of(std::span<const EnumName<E>> names, E value) {
  for (const EnumName<E>& entry : names) {
    if (entry.value == value && !entry.alias) return entry.name;
  }
  return "unknown";  // unreachable for a valid enum value
}

// Only the members the source (and the distribution) uses, as the reader accepts them.
json mie_parameters_json(const MieSpec& mie) {
  json out = {{"radius_um", mie.radius_um},
              {"distribution", to_string(mie.distribution)},
              {"wavelengths", mie.wavelengths},
              {"wavelength_nm", mie.wavelength_nm},
              {"table_size", mie.table_size}};
  if (mie.distribution == DropletDistribution::lognormal) out["sigma_ln"] = mie.sigma_ln;
  if (mie.distribution == DropletDistribution::gamma) out["v_eff"] = mie.v_eff;
  if (mie.distribution != DropletDistribution::mono) out["nodes"] = mie.nodes;
  if (mie.index)
    out["index"] = *mie.index;
  else
    out["temperature_c"] = mie.temperature_c;
  return out;
}

// extinction only where it is "spectral", so that documents and hashes of scenes without it
// stay what they were.
json mie_json(const MieSpec& mie) {
  json out;
  switch (mie.source) {
    case MieSource::preset:
      out = {{"preset", mie.preset}};
      break;
    case MieSource::table:
      return {{"table", mie.table}};
    case MieSource::parameters:
      out = mie_parameters_json(mie);
      break;
  }
  if (mie.extinction != MieExtinction::grey) out["extinction"] = to_string(mie.extinction);
  return out;
}
json points_json(const std::vector<TfPoint>& points) {
  json out = json::array();
  for (const TfPoint& p : points) {
    json point{{"value", p.value}, {"color", p.color}, {"opacity", p.opacity}, {"g", p.g}};
    if (p.albedo != 1.0) point["albedo"] = p.albedo;  // today's scenes keep their hash
    out.push_back(std::move(point));
  }
  return out;
}

json labels_json(const LabelMap& labels) {
  json table = json::array();
  for (const LabelEntry& e : labels.table) {
    json entry{{"label", e.label}, {"name", e.name}, {"visible", e.visible}};
    if (!e.points.empty()) {
      entry["points"] = points_json(e.points);
    } else {
      entry["color"] = e.color;
      entry["opacity"] = e.opacity;
      entry["g"] = e.g;
      entry["albedo"] = e.albedo;
    }
    table.push_back(std::move(entry));
  }
  json out{{"table", std::move(table)}, {"unlisted", to_string(labels.unlisted)}};
  if (!labels.id.empty()) out["id"] = labels.id;
  return out;
}
}  // namespace

json to_json(const Scene& scene) {
  json volume = json::object();
  switch (scene.volume.kind) {
    case VolumeRef::Kind::id:
      volume["id"] = scene.volume.id;
      break;
    case VolumeRef::Kind::builtin:
      volume["builtin"] = scene.volume.builtin;
      volume["size"] = scene.volume.size;
      break;
    case VolumeRef::Kind::path:
      volume["path"] = scene.volume.path;
      break;
    case VolumeRef::Kind::series:
      volume["series"] = scene.volume.series;
      volume["index"] = scene.volume.index;
      break;
  }
  if (const auto& labels = scene.volume.labels) volume["labels"] = labels_json(*labels);
  // Written only where it is not 1: earlier scenes keep their documents.
  if (scene.volume.downsampled()) volume["downsample"] = scene.volume.downsample;

  const Camera& c = scene.camera;
  const json camera = {{"projection", to_string(c.projection)},
                       {"position", c.position},
                       {"target", c.target},
                       {"up", c.up},
                       {"fov_y_deg", c.fov_y_deg},
                       {"height", c.height}};

  auto light_json = [](const Light& l) {
    json out = {
        {"type", l.type}, {"color", l.color}, {"intensity", l.intensity}, {"ambient", l.ambient}};
    if (l.type == "directional") {
      out["direction"] = l.direction;
    } else {
      out["position"] = l.position;
      out["falloff"] = name_of<Falloff>(kFalloffs, l.falloff);
    }
    if (l.type == "spot") {
      out["target"] = l.target;
      out["cone_angle_deg"] = l.cone_angle_deg;
      out["cone_softness"] = l.cone_softness;
    }
    if (!l.shadows) out["shadows"] = false;  // a shadowed light keeps its document and hash
    return out;
  };

  json transfer_function = json::object();
  if (!scene.transfer_function.points.empty())
    transfer_function["points"] = points_json(scene.transfer_function.points);
  if (scene.transfer_function.opacity_unit_distance) {
    transfer_function["opacity_unit_distance"] = *scene.transfer_function.opacity_unit_distance;
  }
  if (scene.transfer_function.extinction_color) {
    transfer_function["extinction_color"] = *scene.transfer_function.extinction_color;
  }

  const Phase& ph = scene.phase;
  json phase = {{"model", to_string(ph.model)},
                {"g", ph.g},
                {"normalization", to_string(ph.normalization)},
                {"g_source", to_string(ph.g_source)}};
  if (ph.model == PhaseModel::mie) {
    phase["mie"] = mie_json(ph.mie);
    phase["hg_weight"] = ph.hg_weight;
  }

  const Image& im = scene.image;
  const json image = {{"width", im.width},
                      {"height", im.height},
                      {"format", to_string(im.format)},
                      {"background", im.background},
                      {"exposure", im.exposure}};

  const Quality& q = scene.quality;
  json quality = {{"precision", to_string(q.precision)}, {"max_error", q.max_error}};
  if (q.slices) quality["slices"] = *q.slices;
  if (q.light_resolution) quality["light_resolution"] = *q.light_resolution;
  // Written only where it is not the default, so that earlier scenes keep their documents.
  if (q.multiple_scattering != MultipleScattering::off)
    quality["multiple_scattering"] = to_string(q.multiple_scattering);
  if (q.preview) quality["preview"] = true;

  json document = {{"volume", std::move(volume)},
                   {"camera", camera},
                   {"transfer_function", std::move(transfer_function)},
                   {"phase", phase},
                   {"image", image},
                   {"quality", std::move(quality)}};
  if (scene.more_lights.empty()) {
    document["light"] = light_json(scene.light);
  } else {
    json lights = json::array({light_json(scene.light)});
    for (const Light& l : scene.more_lights) lights.push_back(light_json(l));
    document["lights"] = std::move(lights);
  }
  const Clip& cl = scene.clip;
  if (cl.cuts() || cl.shadows != ClipShadows::remove) {
    json clip = {{"shadows", to_string(cl.shadows)}};
    if (cl.box)
      clip["box"] = {
          {"min", cl.box->min}, {"max", cl.box->max}, {"space", to_string(cl.box->space)}};
    if (!cl.planes.empty()) {
      json planes = json::array();
      for (const ClipPlane& p : cl.planes)
        planes.push_back({{"point", p.point}, {"normal", p.normal}});
      clip["planes"] = std::move(planes);
    }
    document["clip"] = std::move(clip);
  }
  if (const auto& sf = scene.surface) {
    document["surface"] = {{"weight", sf->weight},
                           {"gradient", sf->gradient},
                           {"specular", sf->specular},
                           {"shininess", sf->shininess}};
  }
  return document;
}

std::string_view to_string(ImageFormat format) {
  return name_of<ImageFormat>(kImageFormats, format);
}
std::string_view to_string(PhaseModel model) { return name_of<PhaseModel>(kPhaseModels, model); }
std::string_view to_string(Precision precision) {
  return name_of<Precision>(kPrecisions, precision);
}

std::string_view to_string(MultipleScattering mode) {
  return name_of<MultipleScattering>(kMultipleScattering, mode);
}

std::optional<std::string> multiple_scattering_unsupported(const Scene& scene) {
  std::vector<const Light*> lights{&scene.light};
  for (const Light& l : scene.more_lights) lights.push_back(&l);
  for (const Light* l : lights) {
    if (l->type != "directional") return "a " + l->type + " light";
    if (!l->shadows) return std::string("a light with shadows false");
  }
  if (scene.phase.model == PhaseModel::mie) return std::string("phase model mie");
  // The diffusion solve classifies the medium by the transfer function alone.
  if (scene.volume.labels) return std::string("a label map (volume.labels)");
  if (scene.phase.normalization != Normalization::normalized)
    return std::string("phase normalization \"renormalized\", which does not conserve energy");
  if (scene.phase.model == PhaseModel::hg && scene.phase.g_source != GSource::constant)
    return std::string("a g that varies per sample (phase.g_source)");
  return std::nullopt;
}
std::string_view to_string(ClipSpace space) { return name_of<ClipSpace>(kClipSpaces, space); }
std::string_view to_string(ClipShadows shadows) {
  return name_of<ClipShadows>(kClipShadows, shadows);
}
std::string_view to_string(Projection projection) {
  return name_of<Projection>(kProjections, projection);
}
std::string_view to_string(Normalization normalization) {
  return name_of<Normalization>(kNormalizations, normalization);
}
std::string_view to_string(GSource g_source) { return name_of<GSource>(kGSources, g_source); }
std::string_view to_string(MieSource source) { return name_of<MieSource>(kMieSources, source); }
std::string_view to_string(DropletDistribution distribution) {
  return name_of<DropletDistribution>(kDistributions, distribution);
}
std::string_view to_string(MieExtinction extinction) {
  return name_of<MieExtinction>(kMieExtinctions, extinction);
}

std::string_view to_string(UnlistedLabels unlisted) {
  return unlisted == UnlistedLabels::hidden ? "hidden" : "transfer_function";
}

std::string fnv1a_hex(std::string_view text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

std::string canonical_hash(const Scene& scene) { return fnv1a_hex(to_json(scene).dump()); }

}  // namespace penumbra::protocol
