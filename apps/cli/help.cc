#include "apps/cli/help.h"

#include <CLI/CLI.hpp>
#include <cctype>
#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/driver/defaults_yaml.h"
#include "pipeline/driver/stage_list.h"

namespace recon {
namespace {

// README.md's "What comes out" section, compiled in by apps/CMakeLists.txt (one source of truth).
const char* const kArtifacts =
#include "help_artifacts.inc"
    ;

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string out;
  for (const std::string& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

std::vector<std::string> SubcommandNames(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    names.push_back(sub->get_name());
  return names;
}

std::string StagesPage() {
  std::string out = "Stages, in run order (stages.<name> in the job; folders under <workspace>/<session>/):\n\n";
  char line[512];
  std::snprintf(line, sizeof line, "  %-24s %-20s %s\n", "name", "folder", "executable");
  out += line;
  for (const StageDef* d : AllStageDefs()) {
    std::snprintf(line, sizeof line, "  %-24s %-20s %s\n      %s\n", d->name().c_str(), d->folder().c_str(),
                  d->binary().c_str(), d->summary.c_str());
    out += line;
  }
  out +=
      "\nrecon run JOB --only STAGE | --from STAGE | --until STAGE selects stages; each stage also has its own\n"
      "executable (same flags as run, --job JOB.yaml). `recon stages` prints the table alone.\n";
  return out;
}

std::string ExitCodesPage() {
  char text[1200];
  std::snprintf(text, sizeof text,
                "Exit codes (recon and every recon-<stage>):\n\n"
                "  %d    ok, or everything up to date\n"
                "  %d    a stage failed, a write failed (the message names the path), the session is locked, or\n"
                "       a stage's memory estimate is above job.memory_budget_mb (--memory-budget-mb)\n"
                "  %d    usage or job error (unknown key, flag, stage, session; the key path and line are named)\n"
                "  %d    bad or missing input: a missing session folder, corrupt frames over max_failed_fraction,\n"
                "       an output that no longer matches its manifest (recon verify)\n"
                "  130  interrupted by SIGINT, 143 by SIGTERM (the stage stops at an item boundary)\n\n"
                "A job of several sessions exits with the code of the first failed session in job order and\n"
                "lists every session's outcome (\"job: session NAME ok | FAILED ...\") at the end.\n"
                "Errors go to stderr; results and status lines to stdout.\n",
                kExitOk, kExitStageFailed, kExitUsage, kExitBadInput);
  return text;
}

std::string SessionsPage() {
  return "Sessions and bulk runs:\n\n"
         "  --session NAME, --sessions GLOB   select sessions by name or glob ('tum_*'; repeatable)\n"
         "  job.threads                       the thread budget of the whole run (0 = all cores; --threads)\n"
         "  job.sessions_at_once              sessions run side by side, sharing that budget\n"
         "                                    (0 = auto: min(sessions, threads); 1 = one after another;\n"
         "                                    --sessions-at-once)\n\n"
         "Each session's artifacts are byte-identical whatever the split. A session that fails does not\n"
         "stop the others; the run ends with one line per session and exits with the first failure's code.\n"
         "optional: true sessions whose folder is missing are skipped with a SKIPPED line.\n";
}

}  // namespace

std::vector<std::string> HelpTopics() { return {"stages", "job", "artifacts", "sessions", "exit-codes"}; }

std::string HelpPage(const CLI::App& app, const std::string& topic) {
  if (topic.empty()) {
    std::string out = app.get_description() + "\n\nCommands:\n";
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      char line[512];
      std::snprintf(line, sizeof line, "  %-12s %s\n", sub->get_name().c_str(), sub->get_description().c_str());
      out += line;
    }
    out += "\nTopics (recon help TOPIC):\n  " + Join(HelpTopics(), ", ") +
           "\n\nrecon help COMMAND (or recon COMMAND --help) shows a command's flags.\n";
    return out;
  }
  if (topic == "stages") return StagesPage();
  if (topic == "job")
    return "Every job key, with default, type, unit and meaning (= recon defaults):\n\n" + DefaultsYaml();
  if (topic == "artifacts") return std::string("What a run writes:\n") + kArtifacts;
  if (topic == "sessions") return SessionsPage();
  if (topic == "exit-codes") return ExitCodesPage();
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    if (sub->get_name() == topic) return sub->help();
  throw ConfigError("no help topic '" + topic + "'; topics: " + Join(HelpTopics(), ", ") +
                    "; commands: " + Join(SubcommandNames(app), ", "));
}

namespace {
// Text as a roff no-fill block: backslashes escaped, and lines that would read as requests
// (leading '.' or ') guarded with \&.
std::string RoffVerbatim(const std::string& text) {
  std::string out = ".nf\n";
  size_t begin = 0;
  while (begin < text.size()) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(begin, end - begin);
    std::string escaped;
    for (char c : line) escaped += c == '\\' ? std::string("\\e") : std::string(1, c);
    if (!escaped.empty() && (escaped[0] == '.' || escaped[0] == '\'')) escaped = "\\&" + escaped;
    out += escaped + "\n";
    begin = end + 1;
  }
  return out + ".fi\n";
}
}  // namespace

std::string ManPage(const CLI::App& app) {
  std::string out = ".TH RECON 1 \"\" \"rgbd-recon " RECON_VERSION "\" \"User Commands\"\n";
  std::string what = app.get_description();
  if (what.rfind("recon: ", 0) == 0) what.erase(0, 7);
  out += ".SH NAME\nrecon \\- " + what + "\n";
  out += ".SH SYNOPSIS\n.B recon\n.I COMMAND\n[\\fIARGS\\fR]\n.br\n.B recon help\n[\\fITOPIC\\fR|\\fICOMMAND\\fR]\n";
  out += ".SH DESCRIPTION\n" + RoffVerbatim(HelpPage(app, ""));
  out += ".SH COMMANDS\n";
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    out += ".SS " + sub->get_name() + "\n" + RoffVerbatim(sub->help());
  for (const std::string& topic : HelpTopics()) {
    std::string title = topic == "exit-codes" ? "EXIT STATUS" : topic;
    for (char& c : title) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    out += ".SH " + title + "\n" + RoffVerbatim(HelpPage(app, topic));
  }
  return out + ".SH SEE ALSO\nREADME.md of rgbd-recon; recon help TOPIC prints each section above.\n";
}

std::string UnknownSubcommand(const CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return "";
  const std::vector<std::string> names = SubcommandNames(app);
  for (const std::string& n : names)
    if (n == argv[1]) return "";
  return std::string("unknown command '") + argv[1] + "'; commands: " + Join(names, ", ");
}

std::string BashCompletion(const CLI::App& app) {
  const std::string prog = app.get_name().empty() ? "recon" : app.get_name();
  std::string out = "# bash completion for " + prog + " (generated by `" + prog +
                    " completion bash`)\n"
                    "# source it, or install as /usr/share/bash-completion/completions/" +
                    prog +
                    "\n_recon_complete() {\n  local cur prev cmd\n  cur=\"${COMP_WORDS[COMP_CWORD]}\"\n"
                    "  prev=\"${COMP_WORDS[COMP_CWORD-1]}\"\n  cmd=\"${COMP_WORDS[1]}\"\n"
                    "  if [ \"$COMP_CWORD\" -eq 1 ]; then\n    COMPREPLY=($(compgen -W \"" +
                    Join(SubcommandNames(app), " ") + " --help --version\" -- \"$cur\"))\n    return\n  fi\n";
  out += "  case \"$prev\" in\n    --only|--from|--until) COMPREPLY=($(compgen -W \"" + Join(StageNames(), " ") +
         "\" -- \"$cur\")); return ;;\n  esac\n";
  out += "  case \"$cmd\" in\n";
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    std::vector<std::string> flags;
    for (const CLI::Option* opt : sub->get_options())
      for (const std::string& n : opt->get_lnames()) flags.push_back("--" + n);
    std::string words = Join(flags, " ");
    if (sub->get_name() == "help") words += " " + Join(HelpTopics(), " ") + " " + Join(SubcommandNames(app), " ");
    if (sub->get_name() == "completion") words += " bash";
    out += "    " + sub->get_name() + ") COMPREPLY=($(compgen -W \"" + words + "\" -- \"$cur\"))";
    if (sub->get_name() != "help" && sub->get_name() != "completion")
      out += "\n      [[ \"$cur\" != -* ]] && COMPREPLY+=($(compgen -f -- \"$cur\"))";
    out += " ;;\n";
  }
  out += "  esac\n}\ncomplete -o filenames -F _recon_complete " + prog + "\n";
  return out;
}

}  // namespace recon
