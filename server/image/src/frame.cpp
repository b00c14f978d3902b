// Frame encodings in memory through OpenImageIO 2.4 (DESIGN.md section 1): EXR keeps the
// linear premultiplied float32 radiance as it is; PNG and JPEG are display-referred 8-bit.
#include "penumbra/image/frame.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>

#include "shared_math.h"
#include "text_fields.h"

namespace penumbra::image {
namespace {

namespace oiio = OIIO;

// NaN -> 0, then clamp to [0, 1] (+Inf -> 1, -Inf -> 0): a broken pixel never breaks a frame.
double sanitize_unit(double v) { return std::isnan(v) ? 0.0 : std::clamp(v, 0.0, 1.0); }

// Linear [0, 1] -> sRGB byte, rounded to nearest.
std::uint8_t srgb_byte(double linear) {
  return std::uint8_t(std::lround(shared::f64::pen_srgb_encode(sanitize_unit(linear)) * 255.0));
}

std::uint8_t linear_byte(double v) { return std::uint8_t(std::lround(sanitize_unit(v) * 255.0)); }

Error encode_error(std::string_view format, const std::string& detail) {
  return Error{"encode_failed",
               "could not encode the frame as " + std::string(format) + ": " +
                   (detail.empty() ? "unknown OpenImageIO error" : detail),
               ""};
}

Error decode_error(const std::string& detail) {
  return Error{"decode_failed", "could not decode the image: " + detail, ""};
}

// PNG: exposure * L, un-premultiplied (PNG stores straight alpha), sRGB colour, linear alpha.
std::vector<std::uint8_t> to_png_pixels(const Frame& frame, double exposure) {
  std::vector<std::uint8_t> pixels(frame.rgba.size());
  for (std::size_t i = 0; i < frame.rgba.size(); i += 4) {
    const double alpha = sanitize_unit(frame.rgba[i + 3]);
    for (int c = 0; c < 3; ++c) {
      const double premultiplied = exposure * double(frame.rgba[i + c]);
      const double straight = alpha > 0.0 ? premultiplied / alpha : 0.0;  // clamped below
      pixels[i + c] = srgb_byte(straight);
    }
    pixels[i + 3] = linear_byte(alpha);
  }
  return pixels;
}

// JPEG: no alpha, so the premultiplied colour as is, i.e. the frame composited over black.
std::vector<std::uint8_t> to_jpeg_pixels(const Frame& frame, double exposure) {
  const std::size_t count = frame.rgba.size() / 4;
  std::vector<std::uint8_t> pixels(count * 3);
  for (std::size_t p = 0; p < count; ++p) {
    for (int c = 0; c < 3; ++c)
      pixels[p * 3 + c] = srgb_byte(exposure * double(frame.rgba[p * 4 + c]));
  }
  return pixels;
}

Result<std::vector<std::uint8_t>> write_in_memory(std::string_view format, oiio::ImageSpec spec,
                                                  const void* pixels) {
  std::vector<unsigned char> bytes;
  oiio::Filesystem::IOVecOutput proxy(bytes);
  auto out = oiio::ImageOutput::create(std::string("frame.") + std::string(format), &proxy);
  if (!out) return encode_error(format, oiio::geterror());
  oiio::Filesystem::IOProxy* proxy_ptr = &proxy;
  spec.attribute("oiio:ioproxy", oiio::TypeDesc::PTR, &proxy_ptr);
  if (!out->open("frame." + std::string(format), spec) || !out->write_image(spec.format, pixels) ||
      !out->close()) {
    return encode_error(format, out->geterror());
  }
  return std::vector<std::uint8_t>(bytes.begin(), bytes.end());
}

// The plugin for the bytes' signature; empty if none of ours.
std::string_view sniff_format(const std::vector<std::uint8_t>& bytes) {
  const auto starts_with = [&](std::initializer_list<std::uint8_t> magic) {
    return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
  };
  if (starts_with({0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'})) return "png";
  if (starts_with({0x76, 0x2f, 0x31, 0x01})) return "openexr";
  if (starts_with({0xff, 0xd8, 0xff})) return "jpeg";
  return {};
}

// The provenance as "penumbra:<key>" text fields (PNG text chunks, EXR header attributes).
text_fields::Fields provenance_fields(const Provenance& provenance) {
  text_fields::Fields fields;
  for (const auto& [key, value] : provenance) fields.emplace_back(kProvenancePrefix + key, value);
  return fields;
}

// JPEG, whose writer keeps no custom fields: the provenance as a JSON object in its comment,
// which readers take as its ImageDescription. A scene document too long for the one segment is
// left out (the scene_hash names it).
Result<std::string> jpeg_description(const Provenance& provenance) {
  const auto dump = [](bool with_scene, const Provenance& fields) {
    nlohmann::ordered_json object = nlohmann::ordered_json::object();
    for (const auto& [key, value] : fields)
      if (with_scene || key != "scene") object[key] = value;
    return object.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
  };
  std::string text = dump(true, provenance);
  if (text.size() > text_fields::kMaxJpegComment) text = dump(false, provenance);
  if (text.size() > text_fields::kMaxJpegComment)
    return encode_error("jpg", "its provenance is " + std::to_string(text.size()) +
                                   " bytes, more than a JPEG comment holds");
  return text;
}

// "Software": "penumbra <version>" in all three formats. One string per process, so OIIO may
// keep it (text_fields.h says why nothing else goes through the spec).
void add_software(oiio::ImageSpec& spec, const Provenance& provenance) {
  for (const auto& [key, value] : provenance)
    if (key == "version") spec.attribute("Software", "penumbra " + value);
}

// The plugin and its opened input for the bytes; the proxy must outlive the input.
struct OpenedImage {
  std::unique_ptr<oiio::ImageInput> in;
  oiio::ImageSpec spec;
};

Result<OpenedImage> open_image(const std::vector<std::uint8_t>& bytes,
                               oiio::Filesystem::IOMemReader& proxy) {
  const std::string_view plugin = sniff_format(bytes);
  if (plugin.empty()) return decode_error("not a PNG, EXR or JPEG image");
  oiio::Filesystem::IOProxy* proxy_ptr = &proxy;
  oiio::ImageSpec config;
  config.attribute("oiio:ioproxy", oiio::TypeDesc::PTR, &proxy_ptr);
  config.attribute("oiio:UnassociatedAlpha", 1);  // PNG: keep the stored straight alpha
  OpenedImage opened;
  opened.in = oiio::ImageInput::create(plugin, false, &config, &proxy);
  if (!opened.in) return decode_error(oiio::geterror());
  if (!opened.in->open("frame", opened.spec, config)) return decode_error(opened.in->geterror());
  return opened;
}

}  // namespace

bool is_image(const std::vector<std::uint8_t>& bytes) { return !sniff_format(bytes).empty(); }

Result<ImageInfo> read_info(const std::vector<std::uint8_t>& bytes) {
  oiio::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  auto opened = open_image(bytes, proxy);
  if (!opened) return opened.error();
  const oiio::ImageSpec& spec = opened->spec;
  ImageInfo info;
  const std::string_view plugin = sniff_format(bytes);
  info.format = plugin == "openexr" ? "exr" : std::string(plugin);  // the scene's spelling
  info.width = spec.width;
  info.height = spec.height;
  info.channels = spec.nchannels;
  const std::string prefix = kProvenancePrefix;
  for (const oiio::ParamValue& p : spec.extra_attribs) {
    const std::string name = p.name().string();
    if (name.rfind(prefix, 0) == 0 && p.type() == oiio::TypeDesc::STRING)
      info.provenance.emplace_back(name.substr(prefix.size()), p.get_string());
  }
  // JPEG: the fields as a JSON object in the description (jpeg_description).
  const std::string description = spec.get_string_attribute("ImageDescription");
  if (info.provenance.empty() && !description.empty() && description.front() == '{') {
    const auto fields = nlohmann::ordered_json::parse(description, nullptr, false);
    if (fields.is_object())
      for (const auto& [key, value] : fields.items())
        if (value.is_string()) info.provenance.emplace_back(key, value.get<std::string>());
  }
  // By key, whatever the format (EXR keeps its header attributes sorted by name).
  std::sort(info.provenance.begin(), info.provenance.end());
  opened->in->close();
  return info;
}

Result<std::vector<std::uint8_t>> encode(const Frame& frame, protocol::ImageFormat format,
                                         double exposure, const Provenance& provenance) {
  const std::string_view name = format == protocol::ImageFormat::exr    ? "exr"
                                : format == protocol::ImageFormat::jpeg ? "jpg"
                                                                        : "png";
  if (frame.width < 1 || frame.height < 1 ||
      frame.rgba.size() != std::size_t(frame.width) * std::size_t(frame.height) * 4) {
    return encode_error(name, "the frame is " + std::to_string(frame.width) + "x" +
                                  std::to_string(frame.height) + " with " +
                                  std::to_string(frame.rgba.size()) + " floats, not w*h*4");
  }
  switch (format) {
    case protocol::ImageFormat::exr: {
      oiio::ImageSpec spec(frame.width, frame.height, 4, oiio::TypeDesc::FLOAT);
      spec.attribute("compression", "zip");
      spec.attribute("oiio:ColorSpace", "Linear");
      // Left unset, OIIO's EXR writer stamps the wall-clock second as capDate, interning each
      // new second's string for the life of the process; empty, it writes none.
      spec.attribute("DateTime", "");
      add_software(spec, provenance);
      auto bytes = write_in_memory(name, spec, frame.rgba.data());
      if (!bytes || provenance.empty()) return bytes;
      if (auto added = text_fields::add_to_exr(*bytes, provenance_fields(provenance)); !added)
        return added.error();
      return bytes;
    }
    case protocol::ImageFormat::png: {
      const std::vector<std::uint8_t> pixels = to_png_pixels(frame, exposure);
      oiio::ImageSpec spec(frame.width, frame.height, 4, oiio::TypeDesc::UINT8);
      spec.attribute("oiio:ColorSpace", "sRGB");
      // Our values are already straight: without this OIIO would un-premultiply them again.
      spec.attribute("oiio:UnassociatedAlpha", 1);
      add_software(spec, provenance);
      auto bytes = write_in_memory(name, spec, pixels.data());
      if (!bytes || provenance.empty()) return bytes;
      if (auto added = text_fields::add_to_png(*bytes, provenance_fields(provenance)); !added)
        return added.error();
      return bytes;
    }
    case protocol::ImageFormat::jpeg: {
      const std::vector<std::uint8_t> pixels = to_jpeg_pixels(frame, exposure);
      oiio::ImageSpec spec(frame.width, frame.height, 3, oiio::TypeDesc::UINT8);
      spec.attribute("oiio:ColorSpace", "sRGB");
      spec.attribute("Compression", "jpeg:90");
      add_software(spec, provenance);
      auto bytes = write_in_memory(name, spec, pixels.data());
      if (!bytes || provenance.empty()) return bytes;
      auto description = jpeg_description(provenance);
      if (!description) return description.error();
      if (auto added = text_fields::add_to_jpeg(*bytes, *description); !added) return added.error();
      return bytes;
    }
  }
  return encode_error(name, "unknown image format");
}

Result<Frame> decode(const std::vector<std::uint8_t>& bytes) {
  oiio::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  auto opened = open_image(bytes, proxy);
  if (!opened) return opened.error();
  oiio::ImageInput* in = opened->in.get();
  const oiio::ImageSpec& spec = opened->spec;
  const int channels = spec.nchannels;
  if (spec.width < 1 || spec.height < 1 || channels < 1) return decode_error("empty image");
  const std::size_t count = std::size_t(spec.width) * std::size_t(spec.height);

  // 8-bit files come back as stored / 255 exactly; anything else as OIIO's float conversion.
  std::vector<float> stored(count * channels);
  if (spec.format == oiio::TypeDesc::UINT8) {
    std::vector<std::uint8_t> raw(stored.size());
    if (!in->read_image(0, 0, 0, channels, oiio::TypeDesc::UINT8, raw.data())) {
      return decode_error(in->geterror());
    }
    std::transform(raw.begin(), raw.end(), stored.begin(),
                   [](std::uint8_t v) { return float(v) / 255.0f; });
  } else if (!in->read_image(0, 0, 0, channels, oiio::TypeDesc::FLOAT, stored.data())) {
    return decode_error(in->geterror());
  }
  in->close();

  // Grey, grey+alpha, RGB and RGBA all become RGBA (missing alpha = 1).
  Frame frame;
  frame.width = spec.width;
  frame.height = spec.height;
  frame.rgba.resize(count * 4);
  for (std::size_t p = 0; p < count; ++p) {
    const float* s = stored.data() + p * channels;
    float* d = frame.rgba.data() + p * 4;
    const bool grey = channels < 3;
    d[0] = s[0];
    d[1] = grey ? s[0] : s[1];
    d[2] = grey ? s[0] : s[2];
    d[3] = channels == 2 ? s[1] : channels >= 4 ? s[3] : 1.0f;
  }
  return frame;
}

std::string_view mime_type(protocol::ImageFormat format) {
  switch (format) {
    case protocol::ImageFormat::png:
      return "image/png";
    case protocol::ImageFormat::exr:
      return "image/x-exr";
    case protocol::ImageFormat::jpeg:
      return "image/jpeg";
  }
  return "application/octet-stream";
}

}  // namespace penumbra::image
