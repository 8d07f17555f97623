# Files in and out: image folder listings, JSON Lines.
sphered_add_layer(io
  SOURCES image_files.cpp jsonl.cpp jsonl_writer.cpp
          image_decode.cpp   # PNG / PGM-PPM frames, size checked from the header first
          image_encode.cpp   # PNG / JPEG out: saved frames, --annotate, the status page
  DEPENDS common
  PRIVATE_LIBS PNG::PNG JPEG::JPEG)
