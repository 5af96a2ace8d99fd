#pragma once
// The starcal binary run as a user runs it, for the tests of the commands.
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace starcal {

struct Outcome {
  int exit_code;
  std::string output;  // stdout and stderr together
};

// `environment`: assignments put before the command, "NAME=value ".
inline Outcome starcal(const std::string& arguments, const std::string& environment = "") {
  const std::string command = environment + STARCAL_BINARY + " " + arguments + " 2>&1";
  std::FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

}  // namespace starcal
