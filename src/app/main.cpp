// sphshear command line: parses, then calls the library. Exit status 0 on success; otherwise one clear
// line on stderr and a non-zero status (2 bad input or command line, 3 refused long run, 4 packing failed, 5 output error,
// 6 non-finite state, 130 interrupted; `sweep`: 1 when a run failed; `calibrate`: 1 when a member failed or no xi*
// was found).
#include <cstdio>
#include <algorithm>
#include <fstream>
#include <sstream>
#include <map>
#include <optional>

#include <unistd.h>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Kokkos_Core.hpp>
#include <fmt/format.h>

#include "study/analysis.hpp"
#include "study/calibrate.hpp"
#include "io/config.hpp"
#include "app/engine_environment.hpp"
#include "io/file_safety.hpp"
#include "app/kokkos_args.hpp"
#include "engine/openmp_wait.hpp"
#include "study/predict.hpp"
#include "io/provenance.hpp"
#include "engine/run.hpp"
#include "row_chunks.hpp"
#include "io/run_file.hpp"
#include "engine/structure.hpp"
#include "study/sweep.hpp"
#include "io/text_util.hpp"
#include "io/xdmf.hpp"
#include "sphshear_config.hpp"

namespace {

std::string enabled_backends() {
  std::string s;
  auto add = [&](const char* name) { s += s.empty() ? name : std::string(", ") + name; };
#ifdef KOKKOS_ENABLE_SERIAL
  add("Serial");
#endif
#ifdef KOKKOS_ENABLE_OPENMP
  add("OpenMP");
#endif
#ifdef KOKKOS_ENABLE_THREADS
  add("Threads");
#endif
#ifdef KOKKOS_ENABLE_CUDA
  add("Cuda");
#endif
#ifdef KOKKOS_ENABLE_HIP
  add("HIP");
#endif
#ifdef KOKKOS_ENABLE_SYCL
  add("SYCL");
#endif
  return s;
}

// An input file, or standard input for "-" (read once: a second "-" is refused by the caller).
sph::Config load_input(const std::string& file) {
  if (file != "-") return sph::load_config_file(file);
  std::ostringstream text;
  text << std::cin.rdbuf();
  return sph::parse_config(text.str(), "standard input");
}

// CLI11's ExistingFile, with "-" (standard input) allowed.
const CLI::Validator kInputFile(
    [](std::string& path) { return path == "-" ? std::string() : CLI::ExistingFile(path); }, "FILE or -");

int cmd_info(bool json) {
  if (json) {
    std::vector<std::string> backends;
    for (std::string rest = enabled_backends(); !rest.empty();) {
      const std::size_t comma = rest.find(", ");
      backends.push_back(rest.substr(0, comma));
      rest = comma == std::string::npos ? std::string() : rest.substr(comma + 2);
    }
    sph::Json j = sph::Json::object();
    j.set("schema", "sphshear-info/1");
    j.set("version", SPHSHEAR_VERSION_STRING);
    j.set("git_commit", sph::git_commit());
    j.set("kokkos_version", sph::kokkos_version_string());
    j.set("enabled_backends", sph::Json::array_of(backends));
    j.set("build_backend", SPHSHEAR_BACKEND_NAME);
    j.set("run_execution_space", sph::default_execution_space_description());
    j.set("kokkos_default_space", sph::Json::object()
                                      .set("name", Kokkos::DefaultExecutionSpace::name())
                                      .set("concurrency", static_cast<long long>(
                                                              Kokkos::DefaultExecutionSpace().concurrency())));
    j.set("host_instruction_set", std::string(SPHSHEAR_ARCH_NAME).empty() ? std::string("compiler baseline")
                                                                          : "-march=" + std::string(SPHSHEAR_ARCH_NAME));
    j.set("openmp_wait", sph::openmp_wait_description());
    j.set("host_pair_loops_vectorised", static_cast<bool>(sph::kHostVectorUnits));
    j.set("host", sph::host_name());
    std::cout << j.dump();
    return 0;
  }
  std::cout << "sphshear " << SPHSHEAR_VERSION_STRING << "\n"
            << "  git commit:              " << sph::git_commit() << "\n"
            << "  Kokkos version:          " << sph::kokkos_version_string() << "\n"
            << "  enabled backends:        " << enabled_backends() << "\n"
            << "  build backend:           " << SPHSHEAR_BACKEND_NAME << "\n"
            << "  run execution space:     " << sph::default_execution_space_description() << "\n"
            << "  Kokkos default space:    " << Kokkos::DefaultExecutionSpace::name() << " (concurrency "
            << Kokkos::DefaultExecutionSpace().concurrency() << ")\n"
            << "  host instruction set:    "
            << (std::string(SPHSHEAR_ARCH_NAME).empty() ? std::string("compiler baseline")
                                                         : "-march=" + std::string(SPHSHEAR_ARCH_NAME))
            << "\n"
            << "  OpenMP threads wait:     " << sph::openmp_wait_description() << "\n"
            << "  host pair loops:         "
            << (sph::kHostVectorUnits ? "two passes, pair terms vectorised (AVX2 or wider)" : "single loop")
            << "\n";
  return 0;
}

int cmd_run(const std::string& file, const std::vector<std::string>& overrides, bool allow_long,
            const std::string& progress, bool print_config, bool overwrite, bool resume, bool json) {
  sph::Config config = file.empty() ? sph::default_config() : load_input(file);
  sph::apply_overrides(config, overrides);
  sph::validate(config);
  if (print_config) {
    std::cout << sph::to_toml(config);
    return 0;
  }
  sph::RunOptions options;
  options.allow_long = allow_long;
  options.overwrite = overwrite;
  options.resume = resume;
  if (!file.empty() && file != "-") options.input_files.push_back(file);
  options.progress = progress == "none" ? sph::ProgressMode::None
                     : progress == "lines" ? sph::ProgressMode::Lines
                                           : sph::ProgressMode::Auto;
  options.engine = sph::engine_options_from_environment();
  const sph::RunSummary summary = sph::run_case_default(config, options);
  std::cout << (json ? sph::run_summary_json(summary).dump() : sph::format_results_table(summary));
  return 0;
}

int cmd_ensemble(const std::vector<std::string>& files, const std::vector<std::string>& overrides, bool allow_long,
                 const std::string& progress, bool overwrite, bool resume, bool json) {
  std::vector<sph::Config> configs;
  if (std::count(files.begin(), files.end(), std::string("-")) > 1)
    throw sph::ConfigError("standard input ('-') can be only one of the members' inputs");
  for (const std::string& file : files) {
    sph::Config config = load_input(file);
    sph::apply_overrides(config, overrides);
    sph::validate(config);
    const sph::Derived d = sph::derive(config);
    if (d.n_steps > config.run.step_limit && !(allow_long || config.run.allow_long))
      throw sph::RunError(fmt::format("{} needs {} steps, above run.step_limit = {}; allow it with --allow-long or "
                                      "--set run.allow_long=true",
                                      file, d.n_steps, config.run.step_limit),
                          3);
    for (std::size_t k = 0; k < configs.size(); ++k)
      if (configs[k].output.file == config.output.file)
        throw sph::ConfigError(fmt::format("{} and {} both write output.file = '{}'; every member needs its own file",
                                           files[k], file, config.output.file));
    configs.push_back(config);
  }
  sph::RunOptions options;
  options.allow_long = true;
  options.overwrite = overwrite;
  options.resume = resume;
  for (const std::string& file : files)
    if (file != "-") options.input_files.push_back(file);
  options.progress = progress == "none" ? sph::ProgressMode::None
                     : progress == "lines" ? sph::ProgressMode::Lines
                                           : sph::ProgressMode::Auto;
  options.engine = sph::engine_options_from_environment();
  std::vector<sph::MemberOutcome> out;
  try {
    out = sph::run_ensemble_default(configs, options);
  } catch (const std::invalid_argument& e) {
    throw sph::ConfigError(e.what());
  }
  int failed = 0;
  sph::Json members = sph::Json::array();
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (json) {
      sph::Json m = sph::Json::object().set("member", static_cast<long long>(k)).set("input", files[k]);
      m.set("ok", out[k].ok);
      if (out[k].ok)
        m.set("summary", sph::run_summary_json(out[k].summary));
      else
        m.set("error", out[k].error).set("exit_code", out[k].exit_code);
      members.push(m);
    }
    if (out[k].ok) {
      if (!json) std::cout << "member " << k << " (" << files[k] << ")\n" << sph::format_results_table(out[k].summary);
    } else {
      std::cerr << "sphshear: member " << k << " (" << files[k] << "): " << out[k].error << "\n";
      ++failed;
    }
  }
  if (json)
    std::cout << sph::Json::object()
                     .set("schema", "sphshear-ensemble-summary/1")
                     .set("failed", failed)
                     .set("members", members)
                     .dump();
  return failed > 0 ? 1 : 0;
}

int cmd_sweep(const std::string& file, const std::string& tier, int jobs, int threads, int seeds, bool dry_run,
              const std::string& progress, const std::string& engine, bool list_jobs) {
  if (sph::launcher_world_size() > 1 && !sph::sweep_mpi_available())
    throw sph::ConfigError(fmt::format("an MPI launcher started {} processes, but this sphshear is built without MPI "
                                       "(configure with -DSPHSHEAR_ENABLE_MPI=ON and an MPI installed); run one "
                                       "process, or use --list-jobs for a job array",
                                       sph::launcher_world_size()));
  const sph::SweepComm comm = sph::SweepComm::world();
  const sph::SweepSpec spec = sph::load_sweep_spec(file);
  sph::SweepOptions options;
  options.comm = &comm;
  options.list_jobs = list_jobs;
  options.tier = tier;
  options.seeds = seeds;
  options.jobs = jobs;
  options.threads_per_run = threads;
  options.dry_run = dry_run;
  options.engine = engine;
  options.executable = "/proc/self/exe";
  {
    char buf[4096];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    if (n > 0) options.executable.assign(buf, static_cast<std::size_t>(n));
  }
  options.progress = progress == "none" || !comm.root() ? sph::ProgressMode::None
                     : progress == "lines" ? sph::ProgressMode::Lines
                                           : sph::ProgressMode::Auto;
  const sph::SweepOutcome out = sph::run_sweep(spec, options);
  return out.runs_failed > 0 ? 1 : 0;
}

int cmd_analyze(const std::string& sweep_file, std::string prefix, const std::string& branch_name, bool json) {
  const sph::Arrangement branch =
      branch_name.empty() ? sph::Arrangement::Unknown : sph::arrangement_from_string(branch_name);
  if (prefix.empty()) {
    const std::size_t slash = sweep_file.find_last_of('/');
    prefix = (slash == std::string::npos ? std::string() : sweep_file.substr(0, slash + 1)) + "analysis";
  }
  const sph::Analysis a = sph::analyze_sweep_points(sph::load_sweep_points(sweep_file, branch), branch);
  // The sweep by its content, not by a path that means nothing on another machine.
  const std::string laws_source =
      fmt::format("sphshear analyze ({} by sphshear {} at commit {}) of {}", sph::utc_now(), SPHSHEAR_VERSION_STRING,
                  sph::git_commit(), sph::describe_sweep(sweep_file));
  sph::write_analysis(a, prefix, sweep_file, laws_source);
  if (json) {
    sph::Json j = sph::analysis_json(a, sweep_file);
    j.set("laws_source", laws_source);
    j.set("outputs", sph::Json::array_of(std::vector<std::string>{prefix + ".h5", prefix + ".csv", prefix + ".md",
                                                                   prefix + ".laws.toml"}));
    std::cout << j.dump();
  } else {
    std::cout << sph::format_analysis_report(a, sweep_file);
  }
  std::cerr << "[analyze] wrote " << prefix << ".h5, " << prefix << ".csv, " << prefix << ".md, " << prefix
            << ".laws.toml\n";
  return 0;
}

int cmd_predict(const sph::PredictInput& in, double h_over_s, const std::string& fits, bool json) {
  if (h_over_s != 1.0)
    throw sph::ConfigError(fmt::format("--h-over-s = {} is not covered: the fitted laws are for h/s = 1 (the "
                                       "paper's resolution); sweep and analyze at your h/s to predict there",
                                       h_over_s));
  // Without --fits: the reference laws embedded at build time (inputs/reference-laws.toml).
  const sph::ScalingLaws laws = fits.empty() ? sph::reference_scaling_laws() : sph::load_scaling_laws(fits);
  sph::Prediction p;
  try {
    p = sph::predict(laws, in);
  } catch (const std::invalid_argument& e) {
    throw sph::ConfigError(fmt::format("cannot predict: {}", e.what()));
  }
  std::cout << (json ? sph::prediction_json(p, in, laws).dump() : sph::format_prediction(p, in, laws));
  return 0;
}

// The first line of calibrate's result file (calibration_to_toml).
constexpr const char* kCalibrationHeader = "# sphshear calibrate:";

int cmd_calibrate(sph::CalibrateOptions options, const std::string& out_file, const std::string& progress) {
  options.run.engine = sph::engine_options_from_environment();
  options.run.progress = progress == "none" ? sph::ProgressMode::None
                         : progress == "lines" ? sph::ProgressMode::Lines
                                               : sph::ProgressMode::Auto;
  // The result file is checked before the members run: a previous result of calibrate is replaced, anything
  // else is refused.
  try {
    sph::check_output(out_file, "--out", true, "", {}, kCalibrationHeader);
  } catch (const sph::OutputError& e) {
    throw sph::RunError(e.what(), 5);
  }
  const sph::Calibration c = sph::run_calibration(options);
  std::cout << sph::format_calibration(c);
  try {
    sph::write_text_atomically(out_file, sph::calibration_to_toml(c));
  } catch (const sph::OutputError& e) {
    throw sph::RunError(fmt::format("cannot write the result file --out '{}': {}", out_file, e.what()), 5);
  }
  std::cout << "  result file: " << out_file << "\n";
  bool failed = false;
  for (const sph::CalibrationMember& m : c.members) failed = failed || !m.ok;
  return c.fitted && !failed ? 0 : 1;
}

int cmd_validate(const std::string& path, bool require_complete) {
  const std::vector<std::string> problems = sph::validate_run_file_isolated(path, require_complete, 600.0);
  if (problems.empty()) {
    std::cout << path << ": valid " << sph::run_file_schema << " file, status " << sph::read_status(path) << "\n";
    return 0;
  }
  for (const std::string& p : problems) std::cerr << path << ": " << p << "\n";
  return 1;
}

// The structure of every snapshot of a run file (docs/physics.md, "Structure of a state"), as a table; with
// --write, stored as /structure in a file that has none (files written without structure samples).
int cmd_structure(const std::string& path, bool write) {
  const std::map<std::string, double> p = sph::read_parameters(path);
  const double L = p.at("L"), s = p.at("s"), h = p.at("h");
  std::vector<std::pair<std::int64_t, double>> at;
  std::vector<sph::StructureSample> samples;
  std::cout << fmt::format("{:>10} {:>10} {:>11} {:>6} {:>9} {:>9} {:>12}\n", "step", "strain", "layer order",
                           "layers", "Q6", "<q6>", "coordination");
  for (const std::int64_t step : sph::read_snapshot_steps(path)) {
    const sph::Snapshot snap = sph::read_snapshot(path, step);
    const sph::StructureSample x = sph::measure_structure(snap.position, L, snap.lees_edwards_offset, s, h);
    std::cout << fmt::format("{:>10} {:>10.4g} {:>11.4f} {:>6} {:>9.4f} {:>9.4f} {:>12.3f}\n", step, snap.strain,
                             x.layer_order, x.layer_count, x.Q6_global, x.q6_mean, x.coordination);
    at.emplace_back(step, snap.strain);
    samples.push_back(x);
  }
  if (write) {
    try {
      sph::write_structure_series(path, at, samples);
    } catch (const std::exception& e) {
      throw sph::RunError(fmt::format("cannot add /structure to '{}': {}", path, e.what()), 5);
    }
    std::cerr << "[structure] wrote /structure (" << samples.size() << " samples) to " << path << "\n";
  }
  return 0;
}

// The XDMF sidecar of a run file (xdmf.hpp), for files written before runs wrote one, or at another path.
int cmd_xdmf(const std::string& path, std::string out) {
  if (out.empty()) out = sph::xdmf_sidecar_path(path);
  sph::XdmfRun run;
  try {
    run = sph::read_xdmf_run(path, out);
  } catch (const std::exception& e) {
    throw sph::RunError(fmt::format("cannot read '{}': {}", path, e.what()), 5);
  }
  sph::write_xdmf_sidecar(out, run);
  std::cout << "wrote " << out << ": " << run.snapshots.size() << " snapshots of " << run.n_particles
            << " particles from " << run.h5_name << " (open it in ParaView)\n";
  return 0;
}

// Kokkos' command-line options as this program accepts them: the name, and whether it takes "=INTEGER" with
// its smallest allowed value (or "=TEXT" when min is kText, nothing when kFlag). Kokkos 3.4 and 4.x names.
constexpr long kFlag = -1, kText = -2;
struct KokkosOption {
  const char* name;
  long min;
};
constexpr KokkosOption kKokkosOptions[] = {
    {"--kokkos-threads", 1},        {"--kokkos-num-threads", 1},   {"--kokkos-numa", 1},
    {"--kokkos-device-id", 0},      {"--kokkos-num-devices", 1},   {"--kokkos-skip-device", 0},
    {"--kokkos-map-device-id-by", kText}, {"--kokkos-tools-library", kText}, {"--kokkos-tools-libs", kText},
    {"--kokkos-tools-args", kText}, {"--kokkos-help", kFlag},      {"--kokkos-tools-help", kFlag},
    {"--kokkos-disable-warnings", kFlag}, {"--kokkos-tune-internals", kFlag}, {"--kokkos-print-configuration", kFlag},
};

// Checks one --kokkos-* argument before Kokkos sees it (Kokkos 3.4 divides by a thread count of 0 and throws
// uncaught exceptions on "abc" or -5); the message names the argument and what is allowed.
void check_kokkos_option(const std::string& arg) {
  const std::size_t eq = arg.find('=');
  const std::string name = arg.substr(0, eq);
  for (const KokkosOption& o : kKokkosOptions) {
    if (name != o.name) continue;
    if (o.min == kFlag) {
      if (eq != std::string::npos) throw sph::ConfigError(fmt::format("{} takes no value (got '{}')", name, arg));
      return;
    }
    if (eq == std::string::npos || eq + 1 == arg.size())
      throw sph::ConfigError(fmt::format("{} needs a value: {}={}", name, name, o.min == kText ? "TEXT" : "N"));
    if (o.min == kText) return;
    std::string value = arg.substr(eq + 1);
    // --kokkos-num-devices=N[,SKIP]
    if (name == "--kokkos-num-devices" && value.find(',') != std::string::npos) value = value.substr(0, value.find(','));
    long n = 0;
    std::size_t used = 0;
    try {
      n = std::stol(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != value.size() || n < o.min || n > 65536)
      throw sph::ConfigError(fmt::format("{} = '{}' is not allowed: use a whole number from {} to 65536", name,
                                         arg.substr(eq + 1), o.min));
    return;
  }
  std::string names;
  for (const KokkosOption& o : kKokkosOptions) names += std::string(names.empty() ? "" : ", ") + o.name;
  throw sph::ConfigError(fmt::format("unknown Kokkos option '{}' (known: {})", name, names));
}

// Kokkos prints its warnings (OMP_PROC_BIND not set, ...) and --kokkos-help on standard output; they go to
// standard error instead, so that what a command prints on stdout (--print-config, tables) stays clean.
template <class F>
void with_stdout_on_stderr(F&& f) {
  std::cout.flush();
  std::fflush(stdout);
  const int saved = dup(STDOUT_FILENO);
  if (saved >= 0) dup2(STDERR_FILENO, STDOUT_FILENO);
  try {
    f();
  } catch (...) {
    std::cout.flush();
    std::fflush(stdout);
    if (saved >= 0) {
      dup2(saved, STDOUT_FILENO);
      close(saved);
    }
    throw;
  }
  std::cout.flush();
  std::fflush(stdout);
  if (saved >= 0) {
    dup2(saved, STDOUT_FILENO);
    close(saved);
  }
}

// Kokkos for the lifetime of a command, initialised and finalised with its output on stderr.
class KokkosScope {
 public:
  KokkosScope(int argc, char* argv[], int default_threads = 0) : args_(argc, argv, default_threads) {
    with_stdout_on_stderr([&] { Kokkos::initialize(args_.argc(), args_.argv()); });
  }
  ~KokkosScope() {
    with_stdout_on_stderr([] { Kokkos::finalize(); });
  }
  KokkosScope(const KokkosScope&) = delete;
  KokkosScope& operator=(const KokkosScope&) = delete;

 private:
  sph::KokkosArguments args_;  // the thread option under the name this Kokkos knows (kokkos_args.hpp)
};

}  // namespace

int main(int argc, char* argv[]) {
  // Short spin-waits for the OpenMP threads unless the environment chooses (openmp_wait.hpp): this may
  // execute the program again, so it comes before anything else.
  sph::restart_with_short_spin_waits(argv);
  sph::process_started_utc();  // the start time in the files this command writes
  CLI::App app{"sphshear: SPH shear cell with Lees-Edwards boundaries and implicit-viscosity measurement"};
  app.set_version_flag("--version", std::string("sphshear ") + SPHSHEAR_VERSION_STRING);
  app.require_subcommand(1);
  app.footer("Kokkos options (--kokkos-threads=N, ...) are accepted before or after the command.");

  auto* run = app.add_subcommand("run", "run one shear case (the embedded default when no FILE is given)");
  std::string run_file;
  std::vector<std::string> overrides;
  bool allow_long = false, print_config = false;
  std::string progress = "auto";
  run->add_option("FILE", run_file, "TOML input (docs/input.md); - reads it from standard input")->check(kInputFile);
  run->add_option("--set", overrides, "override one key: section.key=value (repeatable)")->take_all();
  run->add_flag("--allow-long", allow_long, "allow runs above run.step_limit steps");
  run->add_option("--progress", progress, "progress display: auto (live line on a terminal), lines, none")
      ->check(CLI::IsMember({"auto", "lines", "none"}));
  run->add_flag("--print-config", print_config, "print the resolved input as TOML and exit");
  bool run_json = false;
  run->add_flag("--json", run_json, "print the results as one JSON document instead of the table (docs/output.md)");
  bool run_overwrite = false;
  run->add_flag("--overwrite", run_overwrite, "replace an existing output.file (a sphshear run file no other process "
                                              "has open; anything else is refused)");
  bool run_resume = false;
  run->add_flag("--resume", run_resume, "continue the run in output.file from its checkpoint (the same input), or "
                                        "start it if there is none; with --overwrite a run of another input is "
                                        "replaced");

  auto* ens = app.add_subcommand("ensemble", "run several cases at once through the ensemble engine (same "
                                             "n_per_side, h_over_s, run.neighbor_skin and run.pair_list)");
  std::vector<std::string> ens_files, ens_overrides;
  bool ens_allow_long = false;
  std::string ens_progress = "auto";
  ens->add_option("FILES", ens_files, "TOML inputs (docs/input.md), one per member; - reads one from standard input")
      ->required()
      ->check(kInputFile);
  ens->add_option("--set", ens_overrides, "override one key of every member: section.key=value (repeatable)")->take_all();
  ens->add_flag("--allow-long", ens_allow_long, "allow runs above run.step_limit steps");
  bool ens_overwrite = false;
  ens->add_flag("--overwrite", ens_overwrite, "replace existing output files (sphshear run files no other process "
                                              "has open)");
  bool ens_resume = false;
  ens->add_flag("--resume", ens_resume, "continue each member from its checkpoint (the same input), start those "
                                        "without one, skip complete ones");
  bool ens_json = false;
  ens->add_flag("--json", ens_json, "print the members' results as one JSON document instead of the tables");
  ens->add_option("--progress", ens_progress, "progress display: auto (live line on a terminal), lines, none")
      ->check(CLI::IsMember({"auto", "lines", "none"}));

  auto* sweep = app.add_subcommand("sweep", "run a parameter sweep (inputs/paper-table1.toml: the paper's Table 1)");
  std::string sweep_file, tier;
  int jobs = 0, threads = 0, sweep_seeds = 0;  // threads 0: --threads-per-run not given; seeds 0: the file's
  bool dry_run = false;
  std::string sweep_progress = "auto";
  sweep->add_option("FILE", sweep_file, "sweep TOML (docs/sweep.md)")->required()->check(CLI::ExistingFile);
  sweep->add_option("--tier", tier, "tier to run (default: the file's default_tier)");
  sweep->add_option("--jobs", jobs, "runs at once (default: one per core)")->check(CLI::Range(0, 1024));
  sweep->add_option("--threads-per-run", threads,
                    "Kokkos threads of each run (default: 1 with processes, all cores with the ensemble engine)")
      ->check(CLI::Range(1, 1024));
  std::string engine = "ensemble";
  sweep->add_option("--engine", engine, "ensemble (default: members stepped together in one process on all cores) or "
                                        "processes (one process per run, --jobs at once)")
      ->check(CLI::IsMember({"ensemble", "processes"}));
  sweep->add_option("--seeds", sweep_seeds, "runs per class with packing.seed, packing.seed + 1, ... (default: the "
                                            "file's [sweep] seeds, 3 if it has none)")
      ->check(CLI::Range(1, 100));
  sweep->add_flag("--dry-run", dry_run, "print the plan and the estimated time, run nothing");
  bool list_jobs = false;
  sweep->add_flag("--list-jobs", list_jobs, "write the pending runs' inputs and print one command per run (for a job "
                                           "array), run nothing; a later sweep of the same file collects them");
  sweep->add_option("--progress", sweep_progress, "progress display: auto, lines, none")
      ->check(CLI::IsMember({"auto", "lines", "none"}));

  auto* analyze = app.add_subcommand("analyze", "fit the scaling laws (Eqs. 16-19) to a sweep's results");
  std::string analyze_file, analyze_prefix;
  analyze->add_option("SWEEP", analyze_file, "sweep file (sweep.h5 of a sweep's output_dir)")
      ->required()
      ->check(CLI::ExistingFile);
  analyze->add_option("--out", analyze_prefix, "output prefix (default: analysis next to the sweep file)");
  bool analyze_json = false;
  analyze->add_flag("--json", analyze_json, "print the fits as one JSON document instead of the report");
  std::string analyze_branch;
  analyze->add_option("--branch", analyze_branch,
                      "fit the seeds on one branch only: layered or disordered (default: all seeds)")
      ->check(CLI::IsMember({"layered", "disordered"}));

  auto* predict = app.add_subcommand("predict", "predict density and viscosity errors at your resolution from fitted laws");
  sph::PredictInput pin{0, 0, 0, 0};
  double h_over_s = 1.0;
  std::string fits_file;
  predict->add_option("--s", pin.spacing, "particle spacing s [m]")->required()->check(CLI::PositiveNumber);
  predict->add_option("--shear-rate", pin.shear_rate, "shear rate [1/s]")->required()->check(CLI::PositiveNumber);
  predict->add_option("--eta0", pin.eta0, "dynamic viscosity [Pa s]")->required()->check(CLI::PositiveNumber);
  predict->add_option("--B", pin.B, "Tait stiffness [Pa]")->required()->check(CLI::PositiveNumber);
  predict->add_option("--rho0", pin.rho0, "reference density [kg/m^3] (default 1000)")->check(CLI::PositiveNumber);
  predict->add_option("--h-over-s", h_over_s, "smoothing length / spacing (the fits cover 1)");
  bool predict_json = false;
  predict->add_flag("--json", predict_json, "print the prediction as one JSON document instead of the table");
  predict->add_option("--fits", fits_file, "fitted laws: PREFIX.h5 or PREFIX.laws.toml of `sphshear analyze` "
                                           "(default: the embedded reference laws)")
      ->check(CLI::ExistingFile);

  auto* calibrate = app.add_subcommand("calibrate", "find the Cleary coefficient xi with S_diss/Sigma_shear = 1 at a "
                                                     "given h/s (docs/calibrate.md)");
  sph::CalibrateOptions cal;
  std::string cal_out = "calibrate.toml", cal_progress = "auto";
  calibrate->add_option("--h-over-s", cal.h_over_s, "smoothing length / spacing, in (0, 3] (default 1)");
  calibrate->add_option("--seeds", cal.seeds, "packing seeds per xi, >= 1 (default 2; packing.seed, packing.seed + 1, ...)");
  calibrate->add_option("--xi0", cal.xi0, "centre of the sampled xi: xi0 * {0.9, 1.0, 1.1} (default 23.9)");
  calibrate->add_option("--total-strain", cal.total_strain, "run length of each member (default: the input's)");
  calibrate->add_option("--set", cal.overrides, "override one key of every member: section.key=value (repeatable)")
      ->take_all();
  calibrate->add_option("--out-dir", cal.out_dir, "directory of the members' run files (default ./calibrate-runs)");
  calibrate->add_option("--out", cal_out, "result file, TOML (default calibrate.toml)");
  calibrate->add_flag("--allow-long", cal.allow_long, "allow members above run.step_limit steps");
  calibrate->add_option("--progress", cal_progress, "progress display: auto (live line on a terminal), lines, none")
      ->check(CLI::IsMember({"auto", "lines", "none"}));

  auto* info = app.add_subcommand("info", "code version, Kokkos version, backends, execution space");
  bool info_json = false;
  info->add_flag("--json", info_json, "print it as one JSON document");
  auto* validate = app.add_subcommand("validate", "check a run file against the HDF5 schema");
  std::string validate_path;
  validate->add_option("FILE", validate_path, "run file (.h5)")->required();
  bool validate_complete = false;
  validate->add_flag("--require-complete", validate_complete,
                     "also fail unless the run is complete (status \"complete\", with /results and a last snapshot)");

  auto* structure = app.add_subcommand("structure", "the structure (g(r), Q6, layer order) of a run file's snapshots");
  std::string structure_path;
  bool structure_write = false;
  structure->add_option("FILE", structure_path, "run file (.h5)")->required()->check(CLI::ExistingFile);
  structure->add_flag("--write", structure_write, "store the samples as /structure in a file that has none");

  auto* xdmf = app.add_subcommand("xdmf", "write the XDMF sidecar of a run file, for ParaView (runs write one "
                                         "themselves)");
  std::string xdmf_path, xdmf_out;
  xdmf->add_option("FILE", xdmf_path, "run file (.h5)")->required()->check(CLI::ExistingFile);
  xdmf->add_option("--out", xdmf_out, "sidecar to write (default: FILE with .xdmf for .h5)");

  // Kokkos' own options (--kokkos-threads=N, ...) pass through CLI11 as extras and go to Kokkos, which is
  // initialised only once a command runs (so --help and --version print without Kokkos' banner).
  // They are accepted before the command too (`sphshear --kokkos-threads=2 run`).
  app.allow_extras();
  for (CLI::App* sub : {run, ens, sweep, analyze, predict, calibrate, info, validate, structure, xdmf})
    sub->allow_extras();
  const std::vector<CLI::App*> commands = {run, ens, sweep, analyze, predict, calibrate, info, validate, structure, xdmf};
  std::string command_names;
  for (const CLI::App* sub : commands) command_names += (command_names.empty() ? "" : ", ") + sub->get_name();
  // The command is the first argument that is not an option: one that is not a command is named, with the list.
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    if (a.empty() || a[0] == '-') continue;
    bool known = false;
    for (const CLI::App* sub : commands) known = known || sub->get_name() == a;
    if (!known) {
      std::cerr << "sphshear: unknown command '" << a << "'; the commands are: " << command_names
                << " (sphshear --help)\n";
      return 2;
    }
    break;
  }
  try {
    app.parse(argc, argv);
    for (CLI::App* sub : commands)
      for (const std::string& extra : sub->remaining())
        if (extra.rfind("--kokkos-", 0) != 0) {
          std::cerr << "sphshear " << sub->get_name() << ": unknown "
                    << (extra.rfind('-', 0) == 0 ? "option" : "argument") << " '" << extra << "' (sphshear "
                    << sub->get_name() << " --help lists what it takes)\n";
          return 2;
        }
    for (const std::string& extra : app.remaining())
      if (extra.rfind("--kokkos-", 0) != 0) {
        std::cerr << "sphshear: unknown option '" << extra << "' (sphshear --help)\n";
        return 2;
      }
  } catch (const CLI::RequiredError& e) {
    if (app.get_subcommands().empty()) {
      std::cerr << "sphshear: a command is required: " << command_names << " (sphshear --help)\n";
      return 2;
    }
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help, the version, or the error
    return code == 0 ? 0 : 2;
  }
  try {
    for (int k = 1; k < argc; ++k)
      if (std::string(argv[k]).rfind("--kokkos-", 0) == 0) check_kokkos_option(argv[k]);
  } catch (const sph::ConfigError& e) {
    std::cerr << "sphshear: " << e.what() << "\n";
    return 2;
  }
  // Under an MPI launcher, a sweep's ranks initialise MPI before Kokkos (sweep_comm.hpp).
  // Each rank's own Kokkos only times the base case: one thread, unless the command line gives the threads.
  std::optional<sph::MpiEnvironment> mpi;
  if (*sweep) mpi.emplace();
  KokkosScope kokkos(argc, argv, sph::MpiEnvironment::active() ? 1 : 0);
  try {
    if (*info) return cmd_info(info_json);
    if (*run)
      return cmd_run(run_file, overrides, allow_long, progress, print_config, run_overwrite, run_resume, run_json);
    if (*validate) return cmd_validate(validate_path, validate_complete);
    if (*structure) return cmd_structure(structure_path, structure_write);
    if (*xdmf) return cmd_xdmf(xdmf_path, xdmf_out);
    if (*predict) return cmd_predict(pin, h_over_s, fits_file, predict_json);
    if (*analyze) return cmd_analyze(analyze_file, analyze_prefix, analyze_branch, analyze_json);
    if (*calibrate) return cmd_calibrate(cal, cal_out, cal_progress);
    if (*ens)
      return cmd_ensemble(ens_files, ens_overrides, ens_allow_long, ens_progress, ens_overwrite, ens_resume, ens_json);
    if (*sweep)
      return cmd_sweep(sweep_file, tier, jobs, threads, sweep_seeds, dry_run, sweep_progress, engine, list_jobs);
  } catch (const sph::ConfigError& e) {
    std::cerr << "sphshear: input error: " << e.what() << "\n";
    return 2;
  } catch (const sph::RunError& e) {
    std::cerr << "sphshear: " << e.what() << "\n";
    return e.exit_code;
  } catch (const sph::OutputError& e) {
    std::cerr << "sphshear: " << e.what() << "\n";
    return 5;
  } catch (const std::exception& e) {
    std::cerr << "sphshear: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
