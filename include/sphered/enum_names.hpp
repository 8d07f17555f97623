#pragma once
// One table per enumeration: the names it has in the configuration, in the
// JSON Lines and in log lines. The table drives parsing (ConfigSection::choice),
// to_string and the "must be one of" message, so adding a value is one line and
// no switch or string comparison elsewhere can fall out of step.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace sphered {

template <class E>
struct EnumName {
  E value;
  const char* name;
};

template <class E, std::size_t N>
using EnumTable = std::array<EnumName<E>, N>;

// The name of v, "?" for a value the table lacks (a programming error).
template <class E, std::size_t N>
constexpr const char* enum_name(const EnumTable<E, N>& table, E v) {
  for (const auto& e : table)
    if (e.value == v) return e.name;
  return "?";
}

template <class E, std::size_t N>
constexpr std::optional<E> enum_value(const EnumTable<E, N>& table, std::string_view name) {
  for (const auto& e : table)
    if (name == e.name) return e.value;
  return std::nullopt;
}

// "a | b | c", for messages.
template <class E, std::size_t N>
std::string enum_names(const EnumTable<E, N>& table) {
  std::string s;
  for (const auto& e : table) s += (s.empty() ? "" : " | ") + std::string(e.name);
  return s;
}

}  // namespace sphered
