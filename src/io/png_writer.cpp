#include "io/png_writer.h"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstring>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"

namespace metro::detail {

struct PngWriter::State {
  std::FILE* file = nullptr;
  png_structp png = nullptr;
  png_infop info = nullptr;
  char message[256] = {0};
  int io_errno = 0;
};

namespace {

void on_error(png_structp png, png_const_charp msg) {
  auto* st = static_cast<char*>(png_get_error_ptr(png));
  std::strncpy(st, msg ? msg : "libpng error", 255);
  png_longjmp(png, 1);
}
void on_warning(png_structp, png_const_charp) {}

// The libpng calls, each guarded by setjmp: nothing with a destructor lives in here.
bool png_begin(png_structp png, png_infop info, std::FILE* f, std::uint32_t w, std::uint32_t h) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_init_io(png, f);
  png_set_compression_level(png, 6);
  png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  return true;
}
bool png_row(png_structp png, const std::uint8_t* row) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_write_row(png, const_cast<png_bytep>(row));
  return true;
}
bool png_end(png_structp png, png_infop info) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_write_end(png, info);
  return true;
}

}  // namespace

PngWriter::PngWriter(const std::string& path, std::uint32_t width, std::uint32_t height)
    : path_(path), part_(path + ".part"), height_(height), s_(new State) {
  s_->file = std::fopen(part_.c_str(), "wb");
  if (!s_->file) {
    int e = errno;
    delete s_;
    s_ = nullptr;
    throw IoError(errno_message(part_, e));
  }
  s_->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, s_->message, on_error, on_warning);
  s_->info = s_->png ? png_create_info_struct(s_->png) : nullptr;
  if (!s_->info || !png_begin(s_->png, s_->info, s_->file, width, height))
    throw IoError(part_ + ": cannot write the PNG: " + s_->message);
}

PngWriter::~PngWriter() {
  if (!s_) return;
  if (s_->png) png_destroy_write_struct(&s_->png, &s_->info);
  if (s_->file) {
    std::fclose(s_->file);
    remove_tree(part_);
  }
  delete s_;
}

void PngWriter::row(const std::uint8_t* rgb) {
  if (rows_ >= height_) throw InternalError(part_ + ": too many PNG rows");
  if (!png_row(s_->png, rgb) || std::ferror(s_->file)) throw IoError(errno_message(part_, errno ? errno : EIO));
  ++rows_;
}

void PngWriter::close() {
  if (rows_ != height_) throw InternalError(part_ + ": PNG rows missing");
  if (!png_end(s_->png, s_->info)) throw IoError(part_ + ": cannot finish the PNG: " + s_->message);
  png_destroy_write_struct(&s_->png, &s_->info);
  std::FILE* f = s_->file;
  s_->file = nullptr;
  if (std::fflush(f) != 0 || std::ferror(f)) {
    int e = errno;
    std::fclose(f);
    throw IoError(errno_message(part_, e));
  }
  if (std::fclose(f) != 0) throw IoError(errno_message(part_, errno));
  rename_file(part_, path_);
}

}  // namespace metro::detail
