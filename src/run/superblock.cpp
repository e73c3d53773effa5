// A killed SWMR writer's superblock flags, cleared (run_file.h: clear_hdf5_status_flags),
// and the checksum HDF5 puts on its superblock.

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/run/run_file.h"

namespace metro {

// ---------------------------------------------------------------------------------------
// lookup3 and the superblock

std::uint32_t jenkins_lookup3(const void* data, std::size_t length, std::uint32_t initval) {
  auto rot = [](std::uint32_t x, int k) { return (x << k) | (x >> (32 - k)); };
  const auto* k = static_cast<const std::uint8_t*>(data);
  std::uint32_t a, b, c;
  a = b = c = 0xdeadbeefu + static_cast<std::uint32_t>(length) + initval;
  while (length > 12) {
    a += k[0] + (std::uint32_t(k[1]) << 8) + (std::uint32_t(k[2]) << 16) + (std::uint32_t(k[3]) << 24);
    b += k[4] + (std::uint32_t(k[5]) << 8) + (std::uint32_t(k[6]) << 16) + (std::uint32_t(k[7]) << 24);
    c += k[8] + (std::uint32_t(k[9]) << 8) + (std::uint32_t(k[10]) << 16) + (std::uint32_t(k[11]) << 24);
    a -= c; a ^= rot(c, 4);  c += b;
    b -= a; b ^= rot(a, 6);  a += c;
    c -= b; c ^= rot(b, 8);  b += a;
    a -= c; a ^= rot(c, 16); c += b;
    b -= a; b ^= rot(a, 19); a += c;
    c -= b; c ^= rot(b, 4);  b += a;
    length -= 12;
    k += 12;
  }
  switch (length) {
    case 12: c += std::uint32_t(k[11]) << 24; [[fallthrough]];
    case 11: c += std::uint32_t(k[10]) << 16; [[fallthrough]];
    case 10: c += std::uint32_t(k[9]) << 8; [[fallthrough]];
    case 9: c += k[8]; [[fallthrough]];
    case 8: b += std::uint32_t(k[7]) << 24; [[fallthrough]];
    case 7: b += std::uint32_t(k[6]) << 16; [[fallthrough]];
    case 6: b += std::uint32_t(k[5]) << 8; [[fallthrough]];
    case 5: b += k[4]; [[fallthrough]];
    case 4: a += std::uint32_t(k[3]) << 24; [[fallthrough]];
    case 3: a += std::uint32_t(k[2]) << 16; [[fallthrough]];
    case 2: a += std::uint32_t(k[1]) << 8; [[fallthrough]];
    case 1: a += k[0]; break;
    case 0: return c;
  }
  c ^= b; c -= rot(b, 14);
  a ^= c; a -= rot(c, 11);
  b ^= a; b -= rot(a, 25);
  c ^= b; c -= rot(b, 16);
  a ^= c; a -= rot(c, 4);
  b ^= a; b -= rot(a, 14);
  c ^= b; c -= rot(b, 24);
  return c;
}

bool clear_hdf5_status_flags(const std::string& path) {
  // Superblock version 2/3 with 8-byte offsets and lengths: signature (8), version,
  // offset size, length size, consistency flags, base address, extension address,
  // end-of-file address, root object header address, checksum: 48 bytes at offset 0.
  static const unsigned char signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw IoError(errno_message(path, errno));
  unsigned char sb[48];
  bool ok = ::pread(fd, sb, sizeof sb, 0) == static_cast<ssize_t>(sizeof sb) && std::memcmp(sb, signature, 8) == 0 &&
            (sb[8] == 2 || sb[8] == 3) && sb[9] == 8 && sb[10] == 8;
  std::uint32_t stored = 0;
  if (ok) {
    std::memcpy(&stored, sb + 44, 4);
    ok = stored == jenkins_lookup3(sb, 44);
  }
  if (!ok) {
    ::close(fd);
    return false;
  }
  struct stat st {};
  ::fstat(fd, &st);
  std::uint64_t eoa;
  std::memcpy(&eoa, sb + 28, 8);
  auto size = static_cast<std::uint64_t>(st.st_size);
  // A writer stopped by a full disk (or a file size limit) may have written the superblock
  // of a file whose last blocks it could not write: HDF5 refuses such a "truncated file",
  // so its end is restored with zeros. Nothing committed lies there (the reader that
  // checked the chunks' digests before this read only what the file holds).
  if (eoa > size) {
    if (::ftruncate(fd, static_cast<off_t>(eoa)) != 0) {
      const int e = errno;
      ::close(fd);
      throw IoError(errno_message(path, e));
    }
    size = eoa;
  }
  if (sb[11] == 0 && eoa >= size) {
    ::close(fd);
    return true;
  }
  sb[11] = 0;
  eoa = std::max(eoa, size);
  std::memcpy(sb + 28, &eoa, 8);
  const std::uint32_t sum = jenkins_lookup3(sb, 44);
  std::memcpy(sb + 44, &sum, 4);
  try {
    pwrite_all(fd, sb, sizeof sb, 0, path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  close_fd(fd, path);
  return true;
}

}  // namespace metro
