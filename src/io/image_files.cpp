#include "io/image_files.hpp"

#include <algorithm>
#include <cctype>
#include <system_error>

namespace sphered {

namespace fs = std::filesystem;

bool has_image_extension(const fs::path& p, std::span<const std::string_view> extensions) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return std::find(extensions.begin(), extensions.end(), ext) != extensions.end();
}

std::optional<std::vector<fs::path>> list_image_files(const fs::path& dir, std::span<const std::string_view> extensions,
                                                      std::string* error, bool include_special) {
  std::error_code ec;
  std::vector<fs::path> out;
  fs::directory_iterator it(dir, ec);
  for (const fs::directory_iterator end; !ec && it != end; it.increment(ec)) {
    std::error_code fec;
    if (!has_image_extension(it->path(), extensions)) continue;
    if (it->is_regular_file(fec))
      out.push_back(it->path());
    else if (include_special && !it->is_directory(fec))
      out.push_back(it->path());
  }
  if (ec) {
    if (error) *error = "cannot read folder '" + dir.string() + "': " + ec.message();
    return std::nullopt;
  }
  std::sort(out.begin(), out.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });
  return out;
}

}  // namespace sphered
