// Label-aware sampling of a label map (volume.labels; shared by GLSL and C++, see
// shared_math.h). Labels are names, not quantities: interpolating them would invent labels
// between two (1 and 3 blend to 2) and colours no label has. Nearest-voxel sampling keeps them
// but draws every boundary as the voxels' staircase. The usual remedy (Hadwiger et al. 2003,
// "High-quality two-level volume rendering of segmented data sets") filters each label's
// indicator function trilinearly and takes the label whose filtered indicator is largest: the
// boundary between two labels is then the trilinear field's 0.5 level set, as smooth as an
// intensity's isosurface, and every sample still has exactly one label. With the eight voxels
// around a sample (c_xyz, x fastest) and its fraction f between them, label L weighs the sum of
// the trilinear weights of the corners that hold L; ties take the first such corner's label in
// the order below, so both renderers pick alike. The renderers pick among slots (the labels'
// classifications, scene::LabelSetup): two labels classified alike need no boundary.

REAL pen_label_weight(int s, int c000, int c100, int c010, int c110, int c001, int c101,
                      int c011, int c111, REAL3 f) {
  REAL3 g = REAL3(1.0) - f;
  REAL w = REAL(0.0);
  w += c000 == s ? g.x * g.y * g.z : REAL(0.0);
  w += c100 == s ? f.x * g.y * g.z : REAL(0.0);
  w += c010 == s ? g.x * f.y * g.z : REAL(0.0);
  w += c110 == s ? f.x * f.y * g.z : REAL(0.0);
  w += c001 == s ? g.x * g.y * f.z : REAL(0.0);
  w += c101 == s ? f.x * g.y * f.z : REAL(0.0);
  w += c011 == s ? g.x * f.y * f.z : REAL(0.0);
  w += c111 == s ? f.x * f.y * f.z : REAL(0.0);
  return w;
}

// Keeps corner label c where its weight w beats the best so far.
void pen_label_keep(int c, REAL w, PEN_INOUT(int) best, PEN_INOUT(REAL) most) {
  best = w > most ? c : best;
  most = max(most, w);
}

int pen_label_pick(int c000, int c100, int c010, int c110, int c001, int c101, int c011,
                   int c111, REAL3 f) {
  int best = c000;
  REAL most = pen_label_weight(c000, c000, c100, c010, c110, c001, c101, c011, c111, f);
  pen_label_keep(c100, pen_label_weight(c100, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c010, pen_label_weight(c010, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c110, pen_label_weight(c110, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c001, pen_label_weight(c001, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c101, pen_label_weight(c101, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c011, pen_label_weight(c011, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  pen_label_keep(c111, pen_label_weight(c111, c000, c100, c010, c110, c001, c101, c011, c111, f),
                 best, most);
  return best;
}
