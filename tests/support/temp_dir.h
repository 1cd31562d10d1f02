// TempDir and ReadFile: scratch files for tests that start binaries (config files, certificates, logs).
#ifndef SPARSEPLAN_TESTS_SUPPORT_TEMP_DIR_H_
#define SPARSEPLAN_TESTS_SUPPORT_TEMP_DIR_H_

#include <string>

namespace sparseplan::testing {

// A fresh folder under the system temporary directory ($TMPDIR or /tmp), removed with everything in it
// when the object dies. Aborts when no folder can be made (a test cannot go on without one).
// Not copyable; File() and path() are safe from any thread.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  // path() + "/" + name; nothing is created.
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The whole content of the file at `path`; empty when it is missing or unreadable.
std::string ReadFile(const std::string& path);

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_TEMP_DIR_H_
