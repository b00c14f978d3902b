// Stateless renders (/v1/render), scenes for interactive clients (/v1/scenes...), and phase
// function evaluation for plots (/v1/phase, /v1/scenes/{id}/phase; the curves themselves in
// routes_phase.cpp).
#include <cmath>
#include <cstdio>
#include <sstream>

#include "api.h"
#include "connections.h"
#include "penumbra/image/frame.h"
#include "penumbra/protocol/api.h"
#include "scene_edit.h"
#include "shared_math.h"

namespace penumbra::http {
namespace {

Result<protocol::Scene> scene_from(const nlohmann::json& document, const Api& api) {
  return protocol::parse_scene(document, api.service_limits());
}

std::string fixed(double v) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << v;
  return s.str();
}

// Three significant digits whatever the size (std::to_string's six decimals print 1e-7 as 0).
std::string scientific(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", v);
  return text;
}

// A frame, or 304 when the client already has it; headers say what was modelled and its cost.
void send_frame(const httplib::Request& req, httplib::Response& res,
                const service::EncodedFrame& f) {
  res.set_header("ETag", f.etag);
  res.set_header("Cache-Control", "no-cache");
  const auto& st = f.stats;
  res.set_header("X-Penumbra-Slices", std::to_string(st.plan.slices));
  res.set_header("X-Penumbra-Light-Resolution", std::to_string(st.plan.light_resolution));
  res.set_header("X-Penumbra-Light-Pass", st.light_pass ? "on" : "off");
  // A point or spot light's grid of optical depths (its light pass), nodes per axis.
  const glm::ivec3 grid = st.plan.grid_nodes;
  res.set_header("X-Penumbra-Light-Grid", grid.x > 0 ? std::to_string(grid.x) + "x" +
                                                           std::to_string(grid.y) + "x" +
                                                           std::to_string(grid.z)
                                                     : "off");
  res.set_header("X-Penumbra-Phase-Path", st.phase_path);
  res.set_header("X-Penumbra-Precision", st.precision);
  res.set_header("X-Penumbra-Preintegrated", st.preintegrated ? "on" : "off");
  res.set_header("X-Penumbra-Space-Skipping", st.space_skipping ? "on" : "off");
  res.set_header("X-Penumbra-Surfaces", st.surfaces ? "on" : "off");
  res.set_header("X-Penumbra-Light-Events", st.light_events ? "on" : "off");
  res.set_header("X-Penumbra-Thin-Light", st.thin_light ? "on" : "off");
  res.set_header("X-Penumbra-Chromatic", st.chromatic ? "on" : "off");
  res.set_header("X-Penumbra-Surface-Term", st.surface_term ? "on" : "off");
  // The images the volume is held in on the device: 1, or its tiles beyond one 3D image.
  res.set_header("X-Penumbra-Volume-Tiles", std::to_string(st.volume_tiles));
  // With a label map (volume.labels): the classifications its samples choose among.
  if (st.label_slots > 0) res.set_header("X-Penumbra-Label-Slots", std::to_string(st.label_slots));
  // Multiple scattering (quality.multiple_scattering): whether the frame models it, why (for
  // "auto" and "on": the share of the radiance it is, and the approximation's error), and the
  // time its diffuse field's solve took (0 when the field was cached).
  res.set_header("X-Penumbra-Multiple-Scattering", st.multiple_scattering ? "on" : "off");
  if (!st.multiple_scattering_reason.empty())
    res.set_header("X-Penumbra-Multiple-Scattering-Reason", st.multiple_scattering_reason);
  res.set_header("X-Penumbra-Multiple-Ms", fixed(st.multiple_ms));
  // The model's error against the path tracer where the scene asked multiple scattering to be
  // considered ("auto", "on"): what single scattering misses, or the approximation's error.
  res.set_header("X-Penumbra-Model-Error",
                 std::isfinite(st.model_error) ? scientific(st.model_error) : "not_estimated");
  // Several lights: how many, and each one's slices ("0" for a light that is off).
  res.set_header("X-Penumbra-Lights", std::to_string(std::max<std::size_t>(1, st.lights.size())));
  if (!st.lights.empty()) {
    std::string slices;
    for (const auto& light : st.lights)
      slices += (slices.empty() ? "" : ",") + std::to_string(light.plan.slices);
    res.set_header("X-Penumbra-Light-Slices", slices);
  }
  // An error the renderer did not estimate says so rather than print a number.
  res.set_header("X-Penumbra-Predicted-Error",
                 st.error_estimated ? scientific(st.predicted_error) : "not_estimated");
  res.set_header("X-Penumbra-Predicted-Light-Error",
                 st.error_estimated ? scientific(st.predicted_light_error) : "not_estimated");
  res.set_header("X-Penumbra-Predicted-Alpha-Error",
                 st.error_estimated ? scientific(st.predicted_alpha_error) : "not_estimated");
  // The share of a ray's radiance that early termination may leave behind (eye_pass.comp).
  res.set_header("X-Penumbra-Early-Termination", scientific(st.plan.early_termination));
  res.set_header("X-Penumbra-Estimate-Ms", fixed(st.estimate_ms));
  res.set_header("X-Penumbra-Estimate-Copy-Ms", fixed(st.estimate_copy_ms));
  res.set_header("X-Penumbra-Chunks", std::to_string(st.plan.chunks));
  res.set_header("X-Penumbra-Render-Ms", fixed(st.render_ms));
  res.set_header("X-Penumbra-Encode-Ms", fixed(f.encode_ms));
  res.set_header("X-Penumbra-Queue-Ms", fixed(f.queue_ms));
  res.set_header("X-Penumbra-Load-Ms", fixed(f.load_ms));
  res.set_header("X-Penumbra-Upload-Ms", fixed(st.upload_ms));
  res.set_header("X-Penumbra-Cache", f.cached ? "hit" : "miss");
  // quality.preview: which copy of the volume the frame shows ("full", or the low-resolution
  // copy's box-averaging factors per axis, e.g. "4x4x2").
  const auto& c = f.volume_copy;
  res.set_header("X-Penumbra-Volume-Copy", f.from_copy()
                                               ? std::to_string(c[0]) + "x" + std::to_string(c[1]) +
                                                     "x" + std::to_string(c[2])
                                               : "full");
  res.set_header("Server-Timing",
                 "load;dur=" + fixed(f.load_ms) + ", queue;dur=" + fixed(f.queue_ms) +
                     ", upload;dur=" + fixed(st.upload_ms) + ", render;dur=" + fixed(st.render_ms) +
                     ", encode;dur=" + fixed(f.encode_ms));
  if (req.get_header_value("If-None-Match") == f.etag) {
    res.status = 304;
    return;
  }
  res.status = 200;
  res.set_content(std::string(f.bytes.begin(), f.bytes.end()),
                  std::string(image::mime_type(f.format)));
}

void render_and_send(Api& api, const httplib::Request& req, httplib::Response& res,
                     const protocol::Scene& scene, const std::string& supersede_key) {
  // A client that already holds this frame gets 304 without any rendering.
  const std::string etag = service::RenderService::etag_of(scene);
  if (req.get_header_value("If-None-Match") == etag) {
    res.set_header("ETag", etag);
    res.status = 304;
    return;
  }
  // A client may ask for a shorter deadline than the daemon's (e.g. a preview that is useless
  // after 200 ms): X-Penumbra-Deadline-Ms, a positive integer.
  std::chrono::milliseconds deadline{0};
  if (req.has_header("X-Penumbra-Deadline-Ms")) {
    const std::string text = req.get_header_value("X-Penumbra-Deadline-Ms");
    char* end = nullptr;
    const long ms = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || ms < 1 || ms > 3600000)
      return send_error(res, {"invalid_value",
                              "X-Penumbra-Deadline-Ms must be an integer number of milliseconds in "
                              "[1, 3600000], got '" +
                                  text + "'",
                              "X-Penumbra-Deadline-Ms"});
    deadline = std::chrono::milliseconds(ms);
  }
  // A client that closes its connection abandons its frame (connections.h: client_gone).
  auto frame = api.service.render(scene, supersede_key, deadline, [] { return client_gone(); });
  if (!frame) return send_error(res, frame.error());
  send_frame(req, res, *frame);
}

Result<int> samples_param(const std::string& text) {
  if (text.empty()) return 181;
  char* end = nullptr;
  long n = std::strtol(text.c_str(), &end, 10);
  if (*end != '\0' || n < 2 || n > 10000)
    return Error{"out_of_range", "samples must be an integer in [2, 10000]", "samples"};
  return int(n);
}

}  // namespace

void add_render_routes(httplib::Server& server, Api& api) {
  server.Post("/v1/render", [&api](const httplib::Request& req, httplib::Response& res) {
    auto body = parse_body(req);
    if (!body) return send_error(res, body.error());
    auto scene = scene_from(*body, api);
    if (!scene) return send_error(res, scene.error());
    render_and_send(api, req, res, *scene, {});
  });

  server.Post("/v1/phase", [&api](const httplib::Request& req, httplib::Response& res) {
    auto body = parse_body(req);
    if (!body) return send_error(res, body.error());
    if (!body->is_object())
      return send_error(res, {"invalid_type", "the body must be an object", ""});
    int samples = 181;
    nlohmann::json doc = {{"volume", {{"builtin", "box"}}}};
    for (const auto& [key, value] : body->items()) {
      if (key == "phase")
        doc["phase"] = value;
      else if (key == "samples") {
        if (!value.is_number_integer() || value.get<long>() < 2 || value.get<long>() > 10000)
          return send_error(
              res, {"out_of_range", "samples must be an integer in [2, 10000]", "samples"});
        samples = value.get<int>();
      } else {
        return send_error(
            res, {"unknown_field", "unknown field '" + key + "' (allowed: phase, samples)", key});
      }
    }
    auto scene = protocol::parse_scene(doc);
    if (!scene) return send_error(res, scene.error());
    auto curve = phase_curve_json(api, scene->phase, samples);
    if (!curve) return send_error(res, curve.error());
    send_json(res, 200, *curve);
  });

  server.Post("/v1/scenes", [&api](const httplib::Request& req, httplib::Response& res) {
    auto body = parse_body(req);
    if (!body) return send_error(res, body.error());
    auto scene = scene_from(*body, api);
    if (!scene) return send_error(res, scene.error());
    auto id = api.service.create_scene(*scene);
    if (!id) return send_error(res, id.error());
    res.set_header("Location", "/v1/scenes/" + *id);
    send_json(res, 201, {{"id", *id}, {"scene", protocol::to_json(*scene)}});
  });

  server.Get("/v1/scenes", [&api](const httplib::Request&, httplib::Response& res) {
    send_json(res, 200, api.service.scene_ids());
  });

  server.Get("/v1/scenes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    auto scene = api.service.get_scene(req.matches[1]);
    if (!scene) return send_error(res, scene.error());
    send_json(res, 200,
              {{"id", std::string(req.matches[1])}, {"scene", protocol::to_json(*scene)}});
  });

  // JSON merge patch (RFC 7386) over the scene document; the result is validated whole.
  server.Patch("/v1/scenes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    const std::string id = req.matches[1];
    auto scene = api.service.get_scene(id);
    if (!scene) return send_error(res, scene.error());
    auto body = parse_body(req);
    if (!body) return send_error(res, body.error());
    if (!body->is_object())
      return send_error(res, {"invalid_type", "a merge patch must be an object", ""});
    auto updated = scene_from(merge_patched(protocol::to_json(*scene), *body), api);
    if (!updated) return send_error(res, updated.error());
    Status st = api.service.put_scene(id, *updated);
    if (!st) return send_error(res, st.error());
    send_json(res, 200, {{"id", id}, {"scene", protocol::to_json(*updated)}});
  });

  // Replaces one part of a scene: camera, light (or lights: either replaces the other),
  // transfer_function, phase, image, quality, clip or surface.
  server.Put(
      "/v1/scenes/([^/]+)/"
      "(camera|light|lights|transfer_function|phase|image|quality|clip|surface)",
      [&api](const httplib::Request& req, httplib::Response& res) {
        const std::string id = req.matches[1], part = req.matches[2];
        auto scene = api.service.get_scene(id);
        if (!scene) return send_error(res, scene.error());
        auto body = parse_body(req);
        if (!body) return send_error(res, body.error());
        auto updated = scene_from(with_part(protocol::to_json(*scene), part, *body), api);
        if (!updated) return send_error(res, updated.error());
        Status st = api.service.put_scene(id, *updated);
        if (!st) return send_error(res, st.error());
        send_json(res, 200, {{"id", id}, {"scene", protocol::to_json(*updated)}});
      });

  server.Delete("/v1/scenes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    Status st = api.service.delete_scene(req.matches[1]);
    if (!st) return send_error(res, st.error());
    res.status = 204;
  });

  // The scene's current frame. A newer request for the same scene supersedes one still queued.
  server.Get("/v1/scenes/([^/]+)/frame",
             [&api](const httplib::Request& req, httplib::Response& res) {
               const std::string id = req.matches[1];
               auto scene = api.service.get_scene(id);
               if (!scene) return send_error(res, scene.error());
               render_and_send(api, req, res, *scene, "scene:" + id);
             });

  server.Get("/v1/scenes/([^/]+)/phase",
             [&api](const httplib::Request& req, httplib::Response& res) {
               auto scene = api.service.get_scene(req.matches[1]);
               if (!scene) return send_error(res, scene.error());
               auto samples = samples_param(req.get_param_value("samples"));
               if (!samples) return send_error(res, samples.error());
               auto curve = phase_curve_json(api, scene->phase, *samples);
               if (!curve) return send_error(res, curve.error());
               send_json(res, 200, *curve);
             });
}

}  // namespace penumbra::http
