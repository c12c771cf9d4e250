// Fuzz target: services::validate() on samples of every contract type made of arbitrary bytes.
//
// A sample off the wire is outside input: DDS checks its size but not its values, so every byte
// of the generated struct may be anything (strings without a NUL, enums outside their
// enumerators, image sizes beyond the pixel array). validate() refuses it or accepts it; it
// never reads outside the sample or hits undefined behaviour.
//
// Input: byte 0 picks the type (the contract types of tests/support/contract_types.hpp, then
// the bare Header); bit 0 of byte 1 fills the part of the struct the input does not cover by
// repeating the input's last 4 bytes (so a 64 KiB depth frame of one valid depth is a short
// input) instead of zeros; the rest are the struct's bytes from its start.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>

#include "contract_types.hpp"
#include "quadnav/services/validate.hpp"

namespace {

using quadnav::testing::TypeList;

template <class T>
void validate_bytes(const uint8_t* data, size_t size, bool repeat_tail) {
  static_assert(std::is_trivially_copyable_v<T>, "generated contract types are plain C structs");
  // on the heap at its exact size, so that ASan sees a read past its end
  auto* bytes = static_cast<uint8_t*>(::operator new(sizeof(T)));
  const size_t copied = std::min(size, sizeof(T));
  std::memcpy(bytes, data, copied);
  if (repeat_tail && copied >= 4) {
    for (size_t i = copied; i < sizeof(T); ++i) bytes[i] = data[copied - 4 + (i - copied) % 4];
  } else {
    std::memset(bytes + copied, 0, sizeof(T) - copied);
  }
  T* sample = std::launder(reinterpret_cast<T*>(bytes));
  (void)quadnav::services::validate(*sample);
  ::operator delete(bytes);
}

// validate_bytes<T> for the index'th type of the list, or for the Header past its end
template <class... Ts>
void dispatch(TypeList<Ts...>, size_t index, const uint8_t* data, size_t size, bool repeat_tail) {
  static_assert(sizeof...(Ts) == 15, "byte 0 picks one of 16: the contract types and Header");
  size_t i = 0;
  const bool found =
      ((i++ == index ? (validate_bytes<Ts>(data, size, repeat_tail), true) : false) || ...);
  if (!found) validate_bytes<quadnav::msg::Header>(data, size, repeat_tail);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const size_t type_index = data[0] % 16;
  const bool repeat_tail = (data[1] & 1u) != 0;
  dispatch(quadnav::testing::ContractTypes{}, type_index, data + 2, size - 2, repeat_tail);
  return 0;
}
