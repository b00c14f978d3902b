// GLSL side of the shared math: the type names the shared files are written in.
#define REAL float
#define REAL2 vec2
#define REAL3 vec3
#define PEN_OUT(T) out T
#define PEN_INOUT(T) inout T
