#include "io/jsonl_writer.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <vector>

#include <spdlog/spdlog.h>

#include "sphered/error.hpp"

namespace sphered {

namespace {

// Lines are a few kB at most; 256 kB of tail always holds a complete one.
constexpr std::streamoff kTail = 256 * 1024;

bool seq_of_line(const std::string& line, std::uint64_t& seq) {
  const auto k = line.find("\"seq\": ");
  if (k == std::string::npos || line.empty() || line.front() != '{' || line.back() != '}') return false;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(line.c_str() + k + 7, &end, 10);
  if (end == line.c_str() + k + 7) return false;
  seq = v;
  return true;
}

}  // namespace

bool last_jsonl_seq(const std::string& path, std::uint64_t& seq) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size <= 0) return false;
  const std::streamoff from = size > kTail ? size - kTail : 0;
  in.seekg(from);
  std::string tail(static_cast<std::size_t>(size - from), '\0');
  in.read(tail.data(), static_cast<std::streamsize>(tail.size()));
  // Only lines ended by '\n' are complete; scan them from the end.
  std::size_t end = tail.rfind('\n');
  while (end != std::string::npos && end > 0) {
    const std::size_t start = tail.rfind('\n', end - 1);
    const std::size_t b = start == std::string::npos ? 0 : start + 1;
    if (start == std::string::npos && from > 0) return false;  // line began before the tail
    if (seq_of_line(tail.substr(b, end - b), seq)) return true;
    if (start == std::string::npos) break;
    end = start;
  }
  return false;
}

JsonlWriter::JsonlWriter(std::string path, JsonlRotation rotation) : path_(std::move(path)), rotation_(rotation) {
  if (path_ == "-") {
    f_ = stdout;
    stdout_ = true;
    return;
  }
  std::uint64_t last = 0;
  if (last_jsonl_seq(path_, last) || last_jsonl_seq(path_ + ".1", last)) next_seq_ = last + 1;
  open_append();
  if (!f_) throw StartupError("output.jsonl: cannot open '" + path_ + "': " + std::strerror(errno));
  // A line cut by a crash must not swallow the next one.
  if (size_ > 0) {
    std::ifstream in(path_, std::ios::binary);
    in.seekg(-1, std::ios::end);
    char c = 0;
    if (in.get(c) && c != '\n' && std::fputc('\n', f_) != EOF) {
      std::fflush(f_);
      ++size_;
    }
  }
}

JsonlWriter::~JsonlWriter() {
  if (stdout_)
    std::fflush(stdout);
  else if (f_)
    std::fclose(f_);
}

void JsonlWriter::open_append() {
  f_ = std::fopen(path_.c_str(), "a");
  size_ = 0;
  struct stat st {};
  if (f_ && ::fstat(fileno(f_), &st) == 0) size_ = static_cast<std::uint64_t>(st.st_size);
}

bool JsonlWriter::rotate() {
  std::fclose(f_);
  f_ = nullptr;
  const int keep = rotation_.keep;
  if (keep <= 0) {
    std::remove(path_.c_str());
  } else {
    std::remove((path_ + "." + std::to_string(keep)).c_str());
    for (int k = keep - 1; k >= 1; --k)
      std::rename((path_ + "." + std::to_string(k)).c_str(), (path_ + "." + std::to_string(k + 1)).c_str());
    if (std::rename(path_.c_str(), (path_ + ".1").c_str()) != 0)
      spdlog::warn("output.jsonl: cannot rename '{}' to '{}.1': {}", path_, path_, std::strerror(errno));
  }
  open_append();
  ++rotations_;
  return f_ != nullptr;
}

bool JsonlWriter::write(const std::string& line) {
  ++next_seq_;
  if (!stdout_ && rotation_.max_bytes > 0 && size_ > 0 && size_ + line.size() + 1 > rotation_.max_bytes) {
    if (!rotate()) return false;
  }
  if (!f_) {  // a failed rotation: try to reopen on every line
    open_append();
    if (!f_) return false;
  }
  const bool ok = std::fwrite(line.data(), 1, line.size(), f_) == line.size() && std::fputc('\n', f_) != EOF &&
                  std::fflush(f_) == 0;
  if (ok)
    size_ += line.size() + 1;
  else
    std::clearerr(f_);
  return ok;
}

}  // namespace sphered
