// The OpenAPI 3 description of the /v1 API, served at /v1/openapi.json.
#include "api.h"

namespace penumbra::http {

const char* openapi_document() {
  return R"JSON({
  "openapi": "3.0.3",
  "info": {"title": "Penumbra", "version": "1",
           "description": "Remote volume rendering with half-angle slicing (volumetric shadows) and phase functions. Scenes are whole JSON documents (DESIGN.md 2a); volumes are addressed by content hash."},
  "components": {
    "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
    "schemas": {
      "Error": {"type": "object", "required": ["error"], "properties": {"error": {"type": "object",
        "required": ["code", "message"], "properties": {"code": {"type": "string"}, "message": {"type": "string"}, "field": {"type": "string", "nullable": true}}}}},
      "Vec3": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
      "Light": {"type": "object", "additionalProperties": false, "description": "A directional light (direction), or a point or spot light (position; a spot also target and its cone). A field of another type's is a 422.", "properties": {"type": {"enum": ["directional", "point", "spot"], "default": "directional"}, "direction": {"$ref": "#/components/schemas/Vec3", "description": "directional only: toward the light"}, "position": {"$ref": "#/components/schemas/Vec3", "description": "point and spot, required: where the light is (world units), inside or outside the volume"}, "falloff": {"enum": ["inverse_square", "none"], "default": "inverse_square", "description": "point and spot: radiance color * intensity / (r^2 + r_min^2), r_min half a voxel, or color * intensity"}, "target": {"$ref": "#/components/schemas/Vec3", "description": "spot: the point it is aimed at (default the origin)"}, "cone_angle_deg": {"type": "number", "exclusiveMinimum": 0, "maximum": 180, "default": 60, "description": "spot: the cone's full apex angle"}, "cone_softness": {"type": "number", "minimum": 0, "maximum": 1, "default": 0.2, "description": "spot: the share of the cone's half-angle over which it fades to 0 at the rim"}, "color": {"$ref": "#/components/schemas/Vec3"}, "intensity": {"type": "number", "minimum": 0}, "ambient": {"type": "number", "minimum": 0}, "shadows": {"type": "boolean", "default": true, "description": "false: the light casts no shadow (T_light = 1 everywhere), and needs no light pass"}}},
      "Scene": {"type": "object", "required": ["volume"], "additionalProperties": false, "properties": {
        "volume": {"type": "object", "description": "exactly one of id, builtin (with size), path (allowlisted directories only), series (with index)",
                   "properties": {"id": {"type": "string"}, "builtin": {"enum": ["cloud", "box", "sphere", "shell"]}, "size": {"type": "integer", "minimum": 1, "maximum": 512}, "path": {"type": "string"},
                     "series": {"type": "array", "minItems": 1, "maxItems": 1024, "items": {"type": "string"}, "description": "a time series: its frames' volume ids in order (POST /v1/volumes?volume=all answers a 4-D NIfTI's); the daemon prefetches the frames after index"},
                     "index": {"type": "integer", "minimum": 0, "description": "series only: the frame shown"},
                     "labels": {"type": "object", "additionalProperties": false, "description": "a label map (an integer volume of the volume's dims) whose label selects each sample's classification; no id: the volume itself",
                                "properties": {"id": {"type": "string"}, "unlisted": {"enum": ["transfer_function", "hidden"]},
                                               "table": {"type": "array", "maxItems": 255, "items": {"type": "object", "required": ["label"], "additionalProperties": false,
                                                         "properties": {"label": {"type": "integer", "minimum": 0, "maximum": 65535}, "name": {"type": "string", "maxLength": 128}, "visible": {"type": "boolean"},
                                                                        "color": {"$ref": "#/components/schemas/Vec3"}, "opacity": {"type": "number", "minimum": 0, "maximum": 1}, "g": {"type": "number", "minimum": -0.9999, "maximum": 0.9999},
                                                                        "albedo": {"type": "number", "minimum": 0, "maximum": 1}, "points": {"type": "array", "description": "a transfer function of the label's own, instead of color, opacity, g and albedo"}}}}}}}},
        "camera": {"type": "object", "properties": {"projection": {"enum": ["perspective", "orthographic"]}, "position": {"$ref": "#/components/schemas/Vec3"}, "target": {"$ref": "#/components/schemas/Vec3"}, "up": {"$ref": "#/components/schemas/Vec3"}, "fov_y_deg": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 170}, "height": {"type": "number"}}},
        "light": {"$ref": "#/components/schemas/Light"},
        "lights": {"type": "array", "minItems": 1, "maxItems": 4, "items": {"$ref": "#/components/schemas/Light"}, "description": "several lights (not with light): the frame is the sum of each light's frame, each with its own half-angle slicing and shadows; the ambient terms add up"},
        "transfer_function": {"type": "object", "properties": {"points": {"type": "array", "items": {"type": "object", "required": ["value"], "properties": {"value": {"type": "number"}, "color": {"$ref": "#/components/schemas/Vec3"}, "opacity": {"type": "number", "minimum": 0, "maximum": 1}, "g": {"type": "number", "minimum": -0.9999, "maximum": 0.9999}, "albedo": {"type": "number", "minimum": 0, "maximum": 1, "default": 1, "description": "single-scattering albedo: the point scatters albedo * color of the light it removes and absorbs the rest"}}}}, "opacity_unit_distance": {"type": "number", "exclusiveMinimum": 0}, "extinction_color": {"type": "array", "items": {"type": "number", "minimum": 0.001, "maximum": 1000}, "minItems": 3, "maxItems": 3, "description": "chromatic attenuation: channel c's extinction is extinction_color[c] times the opacity's (largest over smallest at most 64); unset: grey"}}},
        "phase": {"type": "object", "additionalProperties": false, "properties": {"model": {"enum": ["isotropic", "hg", "mie"]}, "g": {"type": "number", "minimum": -0.9999, "maximum": 0.9999}, "normalization": {"enum": ["renormalized", "normalized"]}, "g_source": {"enum": ["constant", "transfer_function", "one_minus_alpha"]},
                  "mie": {"$ref": "#/components/schemas/Mie"},
                  "hg_weight": {"type": "number", "minimum": 0, "maximum": 1, "default": 0, "description": "model mie only: p = (1 - hg_weight) * table + hg_weight * HG(g), both in the chosen normalization"}}},
        "image": {"type": "object", "properties": {"width": {"type": "integer", "minimum": 1, "maximum": 4096}, "height": {"type": "integer", "minimum": 1, "maximum": 4096}, "format": {"enum": ["png", "exr", "jpeg"]}, "background": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4}, "exposure": {"type": "number"}}},
        "quality": {"type": "object", "properties": {"slices": {"type": "integer", "minimum": 1, "maximum": 4096}, "light_resolution": {"type": "integer", "minimum": 8, "maximum": 2048}, "precision": {"enum": ["float32", "float16"]}, "max_error": {"type": "number", "exclusiveMinimum": 0, "maximum": 1}, "multiple_scattering": {"enum": ["off", "on", "auto"], "default": "off", "description": "issue 18: off is DESIGN.md's single scattering; on adds the diffuse light of flux-limited diffusion in place of the ambient term (directional lights with shadows, phase hg or isotropic normalized, a constant g; 422 unsupported otherwise); auto turns it on where single scattering misses max_error. Reported as X-Penumbra-Multiple-Scattering and -Reason"}}},
        "surface": {"type": "object", "additionalProperties": false, "description": "the gradient surface term (issue 16): where the gradient is steep a share weight (1 - exp(-(|grad| / gradient)^3)) of the scattering follows a surface's reflectance ((1 - specular) Lambert + specular Blinn-Phong); omitted when off", "properties": {"weight": {"type": "number", "minimum": 0, "maximum": 1, "default": 1}, "gradient": {"type": "number", "exclusiveMinimum": 0, "maximum": 100, "default": 0.1, "description": "value range per voxel at which the share is 63% of weight"}, "specular": {"type": "number", "minimum": 0, "maximum": 1, "default": 0}, "shininess": {"type": "number", "minimum": 1, "maximum": 10000, "default": 32}}},
        "clip": {"type": "object", "additionalProperties": false, "description": "parts of the volume removed (issue 16); omitted from the canonical document when there are none", "properties": {"box": {"type": "object", "required": ["min", "max"], "additionalProperties": false, "properties": {"min": {"$ref": "#/components/schemas/Vec3"}, "max": {"$ref": "#/components/schemas/Vec3", "description": "> min on every axis"}, "space": {"enum": ["world", "voxel"], "default": "world", "description": "voxel: voxel i's centre at i, the volume spanning [-0.5, n - 0.5]"}}}, "planes": {"type": "array", "maxItems": 6, "items": {"type": "object", "required": ["point", "normal"], "additionalProperties": false, "properties": {"point": {"$ref": "#/components/schemas/Vec3"}, "normal": {"$ref": "#/components/schemas/Vec3", "description": "non-zero; the plane keeps the side it points into"}}}}, "shadows": {"enum": ["remove", "keep"], "default": "remove", "description": "remove: the clipped part casts no shadow (light falls through the cut); keep: it still does"}}}}},
      "MieExtinction": {"enum": ["grey", "spectral"], "default": "grey", "description": "spectral: the medium's extinction per channel is the droplets' own, Q_ext over each channel's colour-matching weights relative to its luminance-weighted mean (not with an uploaded table or transfer_function.extinction_color)"},
      "Mie": {"description": "model mie only (default {\"preset\": \"fog\"}): exactly one of preset, table, radius_um; each parameter only where its distribution or medium uses it",
              "oneOf": [
                {"type": "object", "required": ["preset"], "additionalProperties": false, "properties": {"preset": {"enum": ["glory", "fog", "rainbow"]}, "extinction": {"$ref": "#/components/schemas/MieExtinction"}}},
                {"type": "object", "required": ["table"], "additionalProperties": false, "properties": {"table": {"type": "string", "pattern": "^[0-9a-f]{64}$", "description": "id from POST /v1/phase-tables"}}},
                {"type": "object", "required": ["radius_um"], "additionalProperties": false, "properties": {
                  "radius_um": {"type": "number", "exclusiveMinimum": 0, "maximum": 5000, "description": "mono: radius; lognormal: median; gamma: effective radius (um)"},
                  "extinction": {"$ref": "#/components/schemas/MieExtinction"},
                  "distribution": {"enum": ["mono", "lognormal", "gamma"], "default": "mono"},
                  "sigma_ln": {"type": "number", "exclusiveMinimum": 0, "maximum": 1.5, "description": "lognormal only"},
                  "v_eff": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 0.5, "description": "gamma only"},
                  "nodes": {"type": "integer", "minimum": 1, "maximum": 256, "description": "lognormal and gamma only"},
                  "wavelengths": {"type": "integer", "minimum": 1, "maximum": 2000, "default": 200},
                  "wavelength_nm": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2, "default": [380, 780], "description": "[200, 1100] for water"},
                  "index": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2, "description": "[n, k] relative to the medium; absent: water"},
                  "temperature_c": {"type": "number", "minimum": 0, "maximum": 100, "default": 5, "description": "water only"},
                  "table_size": {"type": "integer", "minimum": 16, "maximum": 16384, "default": 1024}}}]},
      "PhaseTable": {"type": "object", "properties": {"id": {"type": "string"}, "kind": {"enum": ["grey", "rgb", "spectral"]}, "channels": {"type": "integer", "description": "value columns as uploaded"}, "angles": {"type": "integer"}, "bytes": {"type": "integer"}, "g": {"type": "array", "items": {"type": "number"}, "description": "asymmetry per sRGB channel"}, "wavelengths_nm": {"type": "array", "items": {"type": "number"}},
        "resampling": {"type": "object", "description": "the table as the renderers sample it against the uploaded rows", "properties": {"size": {"type": "integer"}, "max_rel_error": {"type": "number"}, "max_rel_error_at_deg": {"type": "number"}, "energy_error": {"type": "number"}, "per_channel": {"type": "object"}}}}},
      "Volume": {"type": "object", "properties": {"id": {"type": "string"}, "dims": {"type": "array", "items": {"type": "integer"}}, "spacing": {"$ref": "#/components/schemas/Vec3"}, "dtype": {"enum": ["uint8", "uint16", "float32"]}, "range": {"type": "array", "items": {"type": "number"}}, "voxels": {"type": "integer"}, "file_bytes": {"type": "integer"}, "histogram": {"type": "array", "items": {"type": "integer"}, "description": "256 bins over range (metadata endpoint only)"}, "values": {"type": "array", "items": {"type": "object", "properties": {"value": {"type": "integer"}, "voxels": {"type": "integer"}}}, "description": "the values an integer volume holds, where its range spans at most 256 integers (a label map's labels; metadata endpoint only)"}}}
    },
    "responses": {
      "Error": {"description": "error", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Frame": {"description": "a frame; headers X-Penumbra-Slices, -Light-Resolution, -Light-Pass, -Phase-Path, -Precision, -Chunks, -Render-Ms, -Encode-Ms, -Queue-Ms, -Cache and ETag",
                "content": {"image/png": {}, "image/x-exr": {}, "image/jpeg": {}}}
    }
  },
  "security": [{"bearer": []}],
  "paths": {
    "/healthz": {"get": {"security": [], "summary": "liveness", "responses": {"200": {"description": "alive"}}}},
    "/readyz": {"get": {"summary": "readiness", "responses": {"200": {"description": "ready"}, "503": {"$ref": "#/components/responses/Error"}}}},
    "/metrics": {"get": {"summary": "Prometheus metrics", "responses": {"200": {"description": "text exposition format"}}}},
    "/v1/device": {"get": {"summary": "the Vulkan device chosen, why, and device memory", "responses": {"200": {"description": "device"}}}},
    "/v1/volumes": {
      "get": {"summary": "list volumes", "responses": {"200": {"description": "a JSON array of volumes", "content": {"application/json": {"schema": {"type": "array", "items": {"$ref": "#/components/schemas/Volume"}}}}}}},
      "post": {"summary": "upload a volume: the body is the file (NRRD detected from content) or raw samples described by the query",
               "parameters": [{"name": "dims", "in": "query", "schema": {"type": "string"}, "example": "64,64,32"}, {"name": "dtype", "in": "query", "schema": {"enum": ["uint8", "uint16", "int16", "float32"]}}, {"name": "spacing", "in": "query", "schema": {"type": "string"}}, {"name": "endian", "in": "query", "schema": {"enum": ["little", "big"]}}, {"name": "volume", "in": "query", "schema": {"type": "string"}, "description": "a 4-D NIfTI's volume: its index (0, 1, ...), or all: every volume stored, answered as {series: [ids], volumes: [...]}"}],
               "requestBody": {"content": {"application/octet-stream": {}}},
               "responses": {"201": {"description": "stored", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Volume"}}}}, "200": {"description": "the same data was already stored (same id)"}, "400": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}, "507": {"$ref": "#/components/responses/Error"}}}},
    "/v1/volumes/{id}": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
      "get": {"summary": "volume metadata with histogram", "responses": {"200": {"description": "volume"}, "404": {"$ref": "#/components/responses/Error"}}},
      "delete": {"summary": "delete a volume", "responses": {"204": {"description": "deleted"}, "404": {"$ref": "#/components/responses/Error"}}}},
    "/v1/render": {"post": {"summary": "render a self-contained scene", "parameters": [{"name": "If-None-Match", "in": "header", "schema": {"type": "string"}}, {"name": "X-Penumbra-Deadline-Ms", "in": "header", "description": "this request's deadline, at most the daemon's", "schema": {"type": "integer", "minimum": 1}}],
      "requestBody": {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/Scene"}}}},
      "responses": {"200": {"$ref": "#/components/responses/Frame"}, "304": {"description": "not modified"}, "400": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}, "503": {"$ref": "#/components/responses/Error"}}}},
    "/v1/phase": {"post": {"summary": "evaluate a phase function over [0, 180] degrees", "requestBody": {"content": {"application/json": {"schema": {"type": "object", "properties": {"phase": {"$ref": "#/components/schemas/Scene/properties/phase"}, "samples": {"type": "integer", "minimum": 2, "maximum": 10000}}}}}}, "responses": {"200": {"description": "angles_deg and values; model mie adds values_rgb (per channel; values is their luminance), hg_weight and table"}, "404": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}}}},
    "/v1/phase-tables": {
      "get": {"summary": "list uploaded phase tables", "responses": {"200": {"description": "array", "content": {"application/json": {"schema": {"type": "array", "items": {"$ref": "#/components/schemas/PhaseTable"}}}}}}},
      "post": {"summary": "upload a tabulated phase function: CSV (angle, then r,g,b or one grey column or wavelength columns) or JSON {header, rows}; angles 0..180 degrees, increasing; at most 8 MiB",
               "requestBody": {"content": {"text/csv": {}, "application/json": {}}},
               "responses": {"201": {"description": "stored", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/PhaseTable"}}}}, "200": {"description": "the same table was already stored (same id)"}, "400": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "507": {"$ref": "#/components/responses/Error"}}}},
    "/v1/phase-tables/{id}": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
      "get": {"summary": "one phase table", "responses": {"200": {"description": "table", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/PhaseTable"}}}}, "404": {"$ref": "#/components/responses/Error"}}},
      "delete": {"summary": "delete a phase table", "responses": {"204": {"description": "deleted"}, "404": {"$ref": "#/components/responses/Error"}}}},
    "/v1/scenes": {"get": {"summary": "scene ids", "responses": {"200": {"description": "array of ids"}}},
                   "post": {"summary": "create a scene", "requestBody": {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/Scene"}}}}, "responses": {"201": {"description": "id and canonical scene"}, "429": {"$ref": "#/components/responses/Error"}}}},
    "/v1/scenes/{id}": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
      "get": {"summary": "the scene document", "responses": {"200": {"description": "scene"}}},
      "patch": {"summary": "JSON merge patch (RFC 7386) of the scene document", "responses": {"200": {"description": "scene"}}},
      "delete": {"summary": "delete the scene", "responses": {"204": {"description": "deleted"}}}},
    "/v1/scenes/{id}/{part}": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}, {"name": "part", "in": "path", "required": true, "schema": {"enum": ["camera", "light", "lights", "transfer_function", "phase", "image", "quality", "clip", "surface"]}}],
      "put": {"summary": "replace one part of the scene", "responses": {"200": {"description": "scene"}}}},
    "/v1/scenes/{id}/frame": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
      "get": {"summary": "the scene's current frame; a newer request supersedes a queued older one (409)", "responses": {"200": {"$ref": "#/components/responses/Frame"}, "304": {"description": "not modified"}, "409": {"$ref": "#/components/responses/Error"}, "503": {"$ref": "#/components/responses/Error"}}}},
    "/v1/scenes/{id}/phase": {"parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}, {"name": "samples", "in": "query", "schema": {"type": "integer"}}],
      "get": {"summary": "the scene's phase function over angle", "responses": {"200": {"description": "angles_deg and values"}}}}
  }
})JSON";
}

}  // namespace penumbra::http
