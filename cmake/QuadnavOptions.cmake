# Compiler flags shared by every quadnav target, applied through quadnav_options.
add_library(quadnav_options INTERFACE)
target_compile_options(quadnav_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wcast-align -Wnull-dereference -Wformat=2 -Wimplicit-fallthrough
  $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual>)
if(QUADNAV_WERROR)
  target_compile_options(quadnav_options INTERFACE -Werror)
endif()
if(QUADNAV_SANITIZE)
  target_compile_options(quadnav_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  target_link_options(quadnav_options INTERFACE -fsanitize=address,undefined)
  # GCC 12's sanitizer instrumentation makes -Wmaybe-uninitialized misfire inside libstdc++
  # (std::regex, std::function); the plain build keeps the warning
  target_compile_options(quadnav_options INTERFACE -Wno-maybe-uninitialized)
endif()

# Embeds a text file into a generated C++ source as a std::string_view named NAME in
# namespace quadnav::embedded, so a binary carries its defaults with it.
function(quadnav_embed_text OUT_VAR NAME FILE)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/embedded_${NAME}.cpp)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${FILE} -DOUT=${out} -DNAME=${NAME}
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    DEPENDS ${FILE} ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    COMMENT "Embedding ${FILE}")
  set(${OUT_VAR} ${out} PARENT_SCOPE)
endfunction()
