#include "capture/folder/folder_config.hpp"

#include "sphered/config_section.hpp"

namespace sphered {

void parse_folder_config(ConfigSection& f, bool selected, FolderConfig& c) {
  c.path = f.string("path", c.path);
  c.loop = f.boolean("loop", c.loop);
  if (selected && c.path.empty()) f.fail("path", "<missing>", "required when camera.backend is folder");
  f.finish();
}

}  // namespace sphered
