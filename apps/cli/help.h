// `recon help [TOPIC]` pages and `recon completion bash`, both generated from what the program
// knows (the CLI11 tree, the stage table, the option structs, README's artifact list compiled in),
// so they cannot drift from the command line they describe.
#pragma once

#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace recon {

// The topics `recon help TOPIC` knows, in the order `recon help` lists them.
std::vector<std::string> HelpTopics();
// The page of a topic, or of a subcommand of app (its --help text); throws ConfigError naming
// the valid topics for another word. An empty topic gives the overview.
std::string HelpPage(const CLI::App& app, const std::string& topic);
// A bash completion script for app: subcommands, each one's flags, stage names after --only /
// --from / --until, topics after `help`, file names elsewhere.
std::string BashCompletion(const CLI::App& app);
// recon(1) in roff (man -l): the overview, every command's flags and every topic page, as
// `recon help` prints them; built into share/man/man1/recon.1 by apps/CMakeLists.txt.
std::string ManPage(const CLI::App& app);
// "unknown command 'x'; commands: run, status, ..." when argv[1] names no subcommand of app (and
// is no flag), else "".
std::string UnknownSubcommand(const CLI::App& app, int argc, char** argv);

}  // namespace recon
