# Turns a .spv file into a C++ source defining
#   extern const std::uint32_t <NAME>_spv[]; extern const std::size_t <NAME>_spv_words;
file(READ ${SPV} hex HEX)
# SPIR-V is little-endian 32-bit words: bytes b0 b1 b2 b3 -> 0xb3b2b1b0.
string(REGEX REPLACE "([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])"
       "0x\\4\\3\\2\\1u," words "${hex}")
file(WRITE ${OUT} "#include <cstddef>\n#include <cstdint>\nnamespace penumbra::shaders {\nextern const std::uint32_t ${NAME}_spv[] = {${words}};\nextern const std::size_t ${NAME}_spv_words = sizeof(${NAME}_spv) / 4;\n}\n")
