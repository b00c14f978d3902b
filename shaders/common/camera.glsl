// Eye rays, shared by the eye pass and the CPU reference so both see the same pixels.
// Pixel (px, py) has its centre at (px + 0.5, py + 0.5); row 0 is the top of the image.

const int PEN_PERSPECTIVE = 0;
const int PEN_ORTHOGRAPHIC = 1;

// ndc in [-1, 1]^2, +y up. forward/right/up are orthonormal; `scale` is tan(fov_y / 2) for
// perspective and half the view height (world units) for orthographic; aspect = width/height.
void pen_camera_ray(int projection, REAL3 position, REAL3 forward, REAL3 right, REAL3 up,
                    REAL scale, REAL aspect, REAL2 ndc, PEN_OUT(REAL3) origin,
                    PEN_OUT(REAL3) direction) {
  REAL3 offset = right * (ndc.x * scale * aspect) + up * (ndc.y * scale);
  if (projection == PEN_ORTHOGRAPHIC) {
    origin = position + offset;
    direction = forward;
  } else {
    origin = position;
    direction = normalize(forward + offset);
  }
}

REAL2 pen_pixel_ndc(REAL px, REAL py, REAL width, REAL height) {
  return REAL2(REAL(2) * (px + REAL(0.5)) / width - REAL(1),
               REAL(1) - REAL(2) * (py + REAL(0.5)) / height);
}

// Ray / axis-aligned box [-half, half] intersection. Returns (t_near, t_far); empty when
// t_near >= t_far. Directions with zero components are handled by IEEE infinities; NaN from
// 0 * inf is avoided by nudging zero components.
REAL2 pen_ray_box(REAL3 origin, REAL3 direction, REAL3 half_extent) {
  REAL3 dir = direction;
  const REAL tiny = REAL(1e-30);
  if (abs(dir.x) < tiny) dir.x = tiny;
  if (abs(dir.y) < tiny) dir.y = tiny;
  if (abs(dir.z) < tiny) dir.z = tiny;
  REAL3 inv = REAL3(REAL(1)) / dir;
  REAL3 t0 = (-half_extent - origin) * inv;
  REAL3 t1 = (half_extent - origin) * inv;
  REAL3 tmin = min(t0, t1);
  REAL3 tmax = max(t0, t1);
  REAL t_near = max(max(tmin.x, tmin.y), max(tmin.z, REAL(0)));
  REAL t_far = min(min(tmax.x, tmax.y), tmax.z);
  return REAL2(t_near, t_far);
}
