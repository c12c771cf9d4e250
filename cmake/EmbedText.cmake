# Script mode: writes OUT, a C++ source defining quadnav::embedded::NAME as the text of IN.
file(READ ${IN} content)
set(delim "quadnav_embed")
file(WRITE ${OUT} "// Generated from ${IN}; do not edit.\n#include <string_view>\n"
  "namespace quadnav::embedded {\nextern const std::string_view ${NAME};\n"
  "const std::string_view ${NAME} = R\"${delim}(${content})${delim}\";\n}\n")
