#pragma once
// Shared by the tests that run a command-line tool as a user does
// (sphered-calibrate, sphered-register): the tool as a separate process
// through the shell, so its exit code, stdout and stderr are the ones a user
// sees, with none of the test's own state in it.
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace sphered::test_support {

struct ToolRun {
  int code = -1;  // the exit code; -1 when the tool did not exit normally
  std::string out, err;
};

// The whole file as text ("" when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Runs `'exe' args` (args already quoted for the shell) with stdout and stderr
// sent to stdout.txt and stderr.txt in the existing folder `scratch`.
inline ToolRun run_tool(const std::string& exe, const std::string& args, const std::string& scratch) {
  const std::string out = scratch + "/stdout.txt", err = scratch + "/stderr.txt";
  const std::string cmd = "'" + exe + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  ToolRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

}  // namespace sphered::test_support
