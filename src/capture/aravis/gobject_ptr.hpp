#pragma once
// RAII owners for GObject and GError, so every Aravis object is released on
// every path (including exceptions thrown while a camera is being set up).
#include <memory>
#include <string>

#include <glib-object.h>

namespace sphered::aravis {

struct GObjectUnref {
  void operator()(void* p) const noexcept {
    if (p != nullptr) g_object_unref(p);
  }
};
// Owns one reference (transfer full); reset() drops it.
template <class T>
using GPtr = std::unique_ptr<T, GObjectUnref>;

// Frees memory Aravis hands over with g_malloc (transfer container).
struct GFree {
  void operator()(const void* p) const noexcept { g_free(const_cast<void*>(p)); }
};

// A GError out-parameter that frees itself. Usage: f(..., err.out()); if (err) ...
class GErrorBox {
 public:
  GErrorBox() = default;
  GErrorBox(const GErrorBox&) = delete;
  GErrorBox& operator=(const GErrorBox&) = delete;
  ~GErrorBox() { clear(); }
  GError** out() {
    clear();
    return &e_;
  }
  explicit operator bool() const { return e_ != nullptr; }
  std::string message() const { return e_ != nullptr && e_->message != nullptr ? e_->message : ""; }
  void clear() {
    if (e_ != nullptr) g_error_free(e_);
    e_ = nullptr;
  }

 private:
  GError* e_ = nullptr;
};

}  // namespace sphered::aravis
