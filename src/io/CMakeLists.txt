# Files in and out: image folder listings, JSON Lines.
sphered_add_layer(io
  SOURCES image_files.cpp jsonl.cpp jsonl_writer.cpp
  DEPENDS common)
