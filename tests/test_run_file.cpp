// The run file: crash safety (SIGKILL at random instants, SIGINT, a full disk), resume to
// the same bits, refusal of another run's file, and results independent of the memory
// limit and the thread count.

#include <gtest/gtest.h>
#include <fcntl.h>
#include <hdf5.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <thread>

#include "helpers.h"
#include "metro/run/run_file.h"

extern char** environ;

using namespace metro;
using namespace metro::test;

namespace {

// Starts metro with `args` (no shell), stdout and stderr to files.
// `hook`: METRO_TEST_SIGNAL for the child ("KILL 3 forward: sampling": SIGKILL at the third
// progress update of the forward side's sampling), so that a test interrupts a run at a point of its progress.
pid_t spawn_metro(const std::vector<std::string>& args, const std::string& out, const std::string& err,
                  const std::string& hook = "") {
  std::vector<std::string> all = {METRO_EXE};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<std::string> env_text;
  for (char** e = environ; *e; ++e)
    if (std::string(*e).rfind("METRO_TEST_SIGNAL=", 0) != 0) env_text.push_back(*e);
  if (!hook.empty()) env_text.push_back("METRO_TEST_SIGNAL=" + hook);
  std::vector<char*> env;
  for (auto& e : env_text) env.push_back(e.data());
  env.push_back(nullptr);
  pid_t pid = -1;
  EXPECT_EQ(posix_spawn(&pid, METRO_EXE, &fa, nullptr, argv.data(), env.data()), 0);
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

int wait_exit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Every dataset of a run file, by path, as raw bytes.
std::map<std::string, std::string> datasets_of(const std::string& path) {
  std::map<std::string, std::string> out;
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
  H5Pclose(fapl);
  EXPECT_GE(f, 0) << path;
  if (f < 0) return out;
  auto visit = [](hid_t loc, const char* name, const H5O_info_t* info, void* data) -> herr_t {
    if (info->type != H5O_TYPE_DATASET) return 0;
    auto* m = static_cast<std::map<std::string, std::string>*>(data);
    hid_t ds = H5Dopen2(loc, name, H5P_DEFAULT);
    hid_t ft = H5Dget_type(ds);
    hid_t mt = H5Tget_native_type(ft, H5T_DIR_ASCEND);
    hid_t sp = H5Dget_space(ds);
    hssize_t n = H5Sget_simple_extent_npoints(sp);
    std::string bytes(static_cast<std::size_t>(n) * H5Tget_size(mt), '\0');
    if (n > 0) H5Dread(ds, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data());
    (*m)[name] = bytes;
    H5Sclose(sp);
    H5Tclose(mt);
    H5Tclose(ft);
    H5Dclose(ds);
    return 0;
  };
  H5Ovisit(f, H5_INDEX_NAME, H5_ITER_NATIVE, visit, &out);
  H5Fclose(f);
  return out;
}

void expect_same_datasets(const std::string& a, const std::string& b) {
  auto da = datasets_of(a), db = datasets_of(b);
  ASSERT_GT(da.size(), 40u);
  ASSERT_EQ(da.size(), db.size());
  for (const auto& [name, bytes] : da) {
    ASSERT_TRUE(db.count(name)) << name;
    EXPECT_TRUE(bytes == db[name]) << "dataset " << name << " differs";
  }
}

struct Case {
  std::string a, b;
  std::string step = "0.1";
  std::vector<std::string> extra;  // more options
  std::string memory = "32M";
  std::vector<std::string> args(const std::string& run, const std::string& json) const {
    std::vector<std::string> v = {a, b, "-s", "-l" + step, "-o", run, "--resume", "--memory-limit", memory,
                                  "--json", json, "-q", "--no-progress"};
    v.insert(v.end(), extra.begin(), extra.end());
    return v;
  }
};

Case bunny() {
  return {datasets() + "/stanford_bunny/reconstruction/bun_zipper.ply",
          datasets() + "/stanford_bunny/reconstruction/bun_zipper_res3.ply", "0.1", {}};
}

TEST(RunFile, SuperblockChecksumIsLookup3) {
  Scratch s;
  std::string c = s.write("c.ply", ply_ascii(cube()));
  RunResult r = run_metro(c + " " + c + " -q -o " + s.path("r.h5"));
  ASSERT_EQ(r.code, 0) << r.err;
  std::string bytes = read_file(s.path("r.h5"));
  ASSERT_GE(bytes.size(), 48u);
  std::uint32_t stored;
  std::memcpy(&stored, bytes.data() + 44, 4);
  EXPECT_EQ(jenkins_lookup3(bytes.data(), 44), stored);
  EXPECT_EQ(bytes[11], 0);  // closed cleanly: no "open for writing" flags
  EXPECT_TRUE(clear_hdf5_status_flags(s.path("r.h5")));
  EXPECT_FALSE(clear_hdf5_status_flags(c));  // not HDF5
}

// SIGKILL at points of the run's progress (the ingest, a side's vertices, its chunks), each
// run resumed: the result is bit for bit that of a run never interrupted, faces/upper too.
TEST(RunFile, KilledRunsResumeToTheSameBits) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  Case c = bunny();
  c.step = "0.05";  // about 3.6 million samples a side: a few seconds of work to interrupt
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0) << read_file(s.path("e"));
  // Kills at points of the run's progress (each run resumes the last one's file): in the
  // ingest, before the run file exists, then in each side's sampling. A kill at a side's
  // second chunk comes after its first is committed (the writer holds one chunk at most),
  // so every run moves the file on.
  const std::vector<std::string> points = {"KILL 1 reading", "KILL 2 reading",
                                           "KILL 2 forward: sampling", "KILL 2 forward: sampling", "KILL 2 forward: sampling",
                                           "KILL 1 backward: vertices",
                                           "KILL 2 backward: sampling", "KILL 2 backward: sampling", "KILL 2 backward: sampling",
                                           "KILL 5 backward: sampling"};
  int kills = 0, killed_with_file = 0;
  for (const std::string& point : points) {
    pid_t p = spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e"), point);
    int code = wait_exit(p);
    EXPECT_EQ(code, 128 + SIGKILL) << point << ": " << read_file(s.path("e"));
    kills += code == 128 + SIGKILL;
    killed_with_file += file_exists(s.path("k.h5"));
  }
  EXPECT_EQ(kills, 10);
  EXPECT_GE(killed_with_file, 8);
  const int code = wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e")));
  ASSERT_EQ(code, 0) << read_file(s.path("e"));
  expect_same_datasets(s.path("ref.h5"), s.path("k.h5"));
  EXPECT_EQ(without_timing(read_file(s.path("ref.json"))), without_timing(read_file(s.path("k.json"))));
  EXPECT_FALSE(file_exists(s.path("k.h5.tmp")));  // the resume's temporary files are gone
}

// The run of `c` into k.h5 killed at each of `points` in turn, then resumed to its end:
// every dataset as in ref.h5 (the same run never interrupted) and the report `ref`.
void kill_and_resume(const Case& c, Scratch& s, const std::vector<std::string>& points, const std::string& ref) {
  for (const std::string& point : points) {
    const int code = wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e"), point));
    EXPECT_EQ(code, 128 + SIGKILL) << point << ": " << read_file(s.path("e"));
  }
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  expect_same_datasets(s.path("ref.h5"), s.path("k.h5"));
  EXPECT_EQ(without_timing(ref), without_timing(read_file(s.path("k.json"))));
}

// A raw range image against the reconstruction, registered, with the samples past its
// border and past 0.5% counted apart: killed in each side's sampling and resumed, the
// same datasets (the flags and the chunks' counts apart among them) and report.
TEST(RunFile, KilledRunsResumeToTheSameBitsWithSamplesCountedApart) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  const std::string d = datasets() + "/stanford_bunny/";
  Case c{d + "data/bun045.ply", d + "reconstruction/bun_zipper.ply", "0.05",
         {"--align", d + "data/bun.conf", "--ignore-boundary", "--max-distance", "0.5%"}};
  // Chunks of a few thousand faces, each index in memory (in bricks, most of the whole
  // bunny's samples are far from the scan and slow to locate: docs/performance.md).
  c.memory = "64M";
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  const std::string ref = read_file(s.path("ref.json"));
  ASSERT_NE(ref.find("\"samples_on_boundary\":"), std::string::npos) << ref;
  // The whole bunny's side has samples of both kinds apart.
  const std::size_t back = ref.find("\"backward\":");
  EXPECT_EQ(ref.find("\"samples_beyond\":0,", back), std::string::npos) << ref;
  EXPECT_EQ(ref.find("\"samples_on_boundary\":0,", back), std::string::npos) << ref;
  kill_and_resume(c, s, {"KILL 2 forward: sampling", "KILL 2 backward: sampling"}, ref);
}

// With --feature-edges: killed in a side's feature pass (after its first block of rows,
// before its figures) and in the sampling between, and resumed: the same datasets (the
// feature samples and figures among them) and report as a run never interrupted.
TEST(RunFile, KilledRunsResumeToTheSameBitsWithFeatureEdges) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  Case c = bunny();
  c.step = "0.2";
  c.extra = {"--feature-edges"};
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  const std::string ref = read_file(s.path("ref.json"));
  ASSERT_NE(ref.find("\"feature_edges\": {"), std::string::npos) << ref;
  kill_and_resume(c, s, {"KILL 1 forward: feature edges", "KILL 2 backward: sampling", "KILL 1 backward: feature edges"},
                  ref);
  // A resume without --feature-edges is another run's.
  c.extra.clear();
  EXPECT_EQ(wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k2.json")), s.path("o"), s.path("e"))), 4);
  EXPECT_NE(read_file(s.path("e")).find("--feature-edges"), std::string::npos) << read_file(s.path("e"));
}

// The string after `"key":` in timing's object of `side`.
std::string timing_string(const std::string& json, const std::string& side, const std::string& key) {
  const std::size_t t = json.find("\"timing\":");
  const std::size_t at = json.find("\"" + side + "\":", t);
  const std::size_t k = json.find("\"" + key + "\":", at);
  if (t == std::string::npos || at == std::string::npos || k == std::string::npos) return "";
  const std::size_t open = json.find('"', k + key.size() + 3);
  return json.substr(open + 1, json.find('"', open + 1) - open - 1);
}

// timing.ingest.MESH.decode of a JSON report (-1 if it has none).
double decode_seconds(const std::string& json, const std::string& mesh) {
  const std::size_t at = json.find("\"" + mesh + "\":", json.find("\"ingest\":"));
  const std::size_t d = at == std::string::npos ? at : json.find("\"decode\":", at);
  return d == std::string::npos ? -1.0 : std::strtod(json.c_str() + d + 9, nullptr);
}

// Out of core, both stores on disk and the vertices beyond the table: the vertex pass
// streams each store in its order. A run killed in its forward sampling and resumed reopens
// the stores from its cache with their order frames (the manifest keeps them), so the
// backward side streams again, and the report is that of the run never interrupted.
TEST(RunFile, AResumeStreamsTheVerticesOfTheStoresItReopens) {
  Scratch s;
  Case c{s.write("a.ply", ply_float(triangulated(grid(350, 350, 0, true)))),
         s.write("b.ply", ply_float(triangulated(grid(350, 350, 0.01, true)))), "1", {}};
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  const std::string ref = read_file(s.path("ref.json"));
  EXPECT_EQ(timing_string(ref, "forward", "vertex_path"), "stream") << ref;
  EXPECT_EQ(timing_string(ref, "backward", "vertex_path"), "stream") << ref;
  EXPECT_EQ(wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e"),
                                  "KILL 2 forward: sampling")),
            128 + SIGKILL);
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("k.h5"), s.path("k.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  const std::string k = read_file(s.path("k.json"));
  EXPECT_EQ(timing_string(k, "forward", "vertex_path"), "run file") << k;
  EXPECT_EQ(timing_string(k, "backward", "vertex_path"), "stream") << k;
  // Both stores came from the cache: their ingest stages are all zero.
  for (const char* mesh : {"a", "b"}) EXPECT_EQ(decode_seconds(k, mesh), 0.0) << k;
  EXPECT_EQ(without_timing(ref), without_timing(k));
  expect_same_datasets(s.path("ref.h5"), s.path("k.h5"));
  // A cache of another store format (before 0.6.4 the file's records kept their Morton
  // key; its manifest has no store_format line) is not read: both meshes are ingested
  // again, and the report is the same.
  EXPECT_EQ(wait_exit(spawn_metro(c.args(s.path("o.h5"), s.path("o.json")), s.path("o"), s.path("e"),
                                  "KILL 2 forward: sampling")),
            128 + SIGKILL);
  for (const char* tag : {"a", "b"}) {
    const std::string manifest = s.path("o.h5") + ".tmp/" + tag + ".manifest";
    std::string text = read_file(manifest);
    const std::size_t at = text.find("store_format 2\n");
    ASSERT_NE(at, std::string::npos) << manifest << ": " << text;
    text.erase(at, 15);
    std::ofstream(manifest) << text;
  }
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("o.h5"), s.path("o.json")), s.path("o"), s.path("e"))), 0)
      << read_file(s.path("e"));
  const std::string o = read_file(s.path("o.json"));
  for (const char* mesh : {"a", "b"}) EXPECT_GT(decode_seconds(o, mesh), 0.0) << o;
  EXPECT_EQ(without_timing(ref), without_timing(o));
  expect_same_datasets(s.path("ref.h5"), s.path("o.h5"));
}

TEST(RunFile, SigintCommitsAndExits130) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  const Case c = bunny();
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0);
  // Interrupt the sampling (the ingest has no run file yet), at its third chunk.
  pid_t p = spawn_metro(c.args(s.path("i.h5"), s.path("i.json")), s.path("o"), s.path("e"), "INT 3 forward: sampling");
  const int code = wait_exit(p);
  EXPECT_EQ(code, 130) << read_file(s.path("e"));
  EXPECT_NE(read_file(s.path("e")).find("--resume"), std::string::npos) << read_file(s.path("e"));
  RunSummary sum = RunFile::open_read(s.path("i.h5"))->summary();
  EXPECT_FALSE(sum.complete);
  EXPECT_GE(sum.chunks_committed[0], 1u);
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("i.h5"), s.path("i.json")), s.path("o"), s.path("e"))), 0);
  expect_same_datasets(s.path("ref.h5"), s.path("i.h5"));
}

// A file-size limit (what a full disk does to writes): exit 3 with one line, and the file
// resumes to the same result once there is room.
TEST(RunFile, FullDiskExitsThreeAndStaysResumable) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  const Case c = bunny();
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("ref.h5"), s.path("ref.json")), s.path("o"), s.path("e"))), 0);
  std::string args;
  for (const auto& a : c.args(s.path("d.h5"), s.path("d.json"))) args += a + " ";
  RunResult r = run_metro(args, "ulimit -f 8000;");  // 8 MB: the run file needs about 30
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("metro: error: "), std::string::npos);
  EXPECT_NE(r.err.find("d.h5"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  ASSERT_EQ(wait_exit(spawn_metro(c.args(s.path("d.h5"), s.path("d.json")), s.path("o"), s.path("e"))), 0) << read_file(s.path("e"));
  expect_same_datasets(s.path("ref.h5"), s.path("d.h5"));
}

TEST(RunFile, ResumeRefusesAnotherRunsFile) {
  Scratch s;
  std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  ASSERT_EQ(run_metro(a + " " + b + " -q -o " + s.path("r.h5")).code, 0);
  RunResult r = run_metro(a + " " + b + " -q -o " + s.path("r.h5") + " --resume --seed 7");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("the seed"), std::string::npos) << r.err;
  r = run_metro(a + " " + b + " -q -o " + s.path("r.h5") + " --resume --grid-max-edge 0");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("--grid-max-edge"), std::string::npos) << r.err;
  r = run_metro(a + " " + b + " -q -o " + s.path("r.h5") + " --resume --transform-b '1 0 0 1 0 1 0 0 0 0 1 0 0 0 0 1'");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("the second mesh's transform"), std::string::npos) << r.err;
  r = run_metro(b + " " + a + " -q -o " + s.path("r.h5") + " --resume");
  EXPECT_EQ(r.code, 4);
  r = run_metro(a + " " + b + " -q -s -o " + s.path("r.h5") + " --resume");
  EXPECT_EQ(r.code, 4);
  std::string junk = s.write("junk.h5", "not an hdf5 file");
  r = run_metro(a + " " + b + " -q -o " + junk + " --resume");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("not an HDF5 file"), std::string::npos) << r.err;
  // The same run resumed when complete prints its report again.
  r = run_metro(a + " " + b + " -q -o " + s.path("r.h5") + " --resume");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("samples"), std::string::npos);
}

// The report does not depend on the memory limit (32M: many chunks, stores on disk; 4G:
// one chunk in memory) nor on the thread count, for both sampling modes.
TEST(RunFile, SameReportForAnyMemoryLimitAndThreads) {
  if (!have_datasets()) GTEST_SKIP();
  const Case c = bunny();
  for (const char* mode : {"", "-r"}) {
    std::string ref;
    for (const char* limit : {"32M", "4G"})
      for (const char* threads : {"1", "2"}) {
        RunResult r = run_metro(c.a + " " + c.b + " -s " + mode + " --json - --memory-limit " + limit + " --threads " + threads);
        ASSERT_EQ(r.code, 0) << r.err;
        std::string j = without_timing(r.out);
        if (ref.empty()) ref = j;
        EXPECT_EQ(j, ref) << mode << " " << limit << " " << threads;
      }
  }
}

}  // namespace

// A run file with a flipped byte in its superblock or metadata, or cut short, is refused at
// once (exit 2 or 4, one line), by a query and by --resume: HDF5 does not retry its reads
// (it used to sleep in its retry loop for minutes, deaf to SIGTERM).
TEST(RunFile, DamagedFilesAreRefusedAtOnce) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(6, 6))), b = s.write("b.ply", ply_ascii(grid(5, 5, 0.05, true)));
  const std::string good = s.path("good.h5");
  ASSERT_EQ(run_metro(a + " " + b + " -q -t -s -o " + good).code, 0);
  const std::string bytes = read_file(good);
  std::vector<std::pair<std::string, std::string>> damaged;
  for (std::size_t off : {20, 40, 44, 300, 2000}) {
    std::string d = bytes;
    d[off] = static_cast<char>(d[off] ^ 0xff);
    damaged.push_back({"byte " + std::to_string(off), d});
  }
  damaged.push_back({"4 KB", bytes.substr(0, 4096)});
  damaged.push_back({"half", bytes.substr(0, bytes.size() / 2)});
  for (const auto& [what, content] : damaged) {
    const std::string path = s.write("d.h5", content);
    RunResult q = run_metro("query " + path + " summary");
    EXPECT_TRUE(q.code == 2 || q.code == 4) << what << ": " << q.code << " " << q.err;
    EXPECT_EQ(std::count(q.err.begin(), q.err.end(), '\n'), 1) << what << ": " << q.err;
    RunResult r = run_metro(a + " " + b + " -q -t -s -o " + path + " --resume");
    EXPECT_TRUE(r.code == 2 || r.code == 4) << what << ": " << r.code << " " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << what << ": " << r.err;
    // What the resume cannot repair it leaves untouched (it used to clear the SWMR flags of
    // a cut file, which then no longer opened at all).
    EXPECT_TRUE(read_file(path) == content) << what;
  }
}

// Run files that fuzz_run_file found to crash a reader (tests/fixtures/bad_runs): each is
// exit 2 with one line naming it, for a query and (exit 4) for a resume.
TEST(RunFile, FuzzFindingsAreRefused) {
  for (const char* name : {"fuzz_verify_count.h5"}) {  // verify's count was 1e93 (cast UB)
    SCOPED_TRACE(name);
    Scratch s;
    const std::string path = s.write("r.h5", read_file(fixture(std::string("bad_runs/") + name)));
    const RunResult q = run_metro("query " + path + " summary");
    EXPECT_EQ(q.code, 2) << q.err;
    EXPECT_EQ(std::count(q.err.begin(), q.err.end(), '\n'), 1) << q.err;
    EXPECT_NE(q.err.find(path + ": damaged run file"), std::string::npos) << q.err;
  }
}

// One value of a dataset of a closed run file, replaced in place (an edit, not a flipped
// compressed byte: the chunk digests must see it).
template <class T>
void edit_value(const std::string& path, const char* dataset, hsize_t row, hsize_t col, T value) {
  const hid_t mem = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64;
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0) << path;
  hid_t d = H5Dopen2(f, dataset, H5P_DEFAULT);
  ASSERT_GE(d, 0) << dataset;
  hid_t space = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(space);
  hsize_t start[2] = {row, col}, count[2] = {1, 1};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
  hid_t ms = H5Screate_simple(rank, count, nullptr);
  EXPECT_GE(H5Dwrite(d, mem, ms, space, H5P_DEFAULT, &value), 0);
  H5Sclose(ms);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
}

// A run file's bytes, edited by each case in a copy, must be refused by the case's query:
// exit 2 with one line holding its message.
struct EditCase {
  const char* what;
  std::function<void(const std::string&)> edit;
  const char* query;
  const char* message;
};
template <std::size_t N>
void expect_refused(Scratch& s, const std::string& bytes, const EditCase (&cases)[N]) {
  for (const EditCase& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string path = s.write("d.h5", bytes);
    c.edit(path);
    const RunResult q = run_metro(std::string("query ") + path + c.query);
    EXPECT_EQ(q.code, 2) << q.err;
    EXPECT_EQ(std::count(q.err.begin(), q.err.end(), '\n'), 1) << q.err;
    EXPECT_NE(q.err.find(c.message), std::string::npos) << q.err;
  }
}

// Run files prove themselves: every committed chunk carries digests of its rows and of its
// row of the chunk table, checked by every read; the commit marker must agree with the
// chunk table. An edited sample, an edited accumulator, an edited counter, a "complete"
// flag on a side not done: each is exit 2 with one line naming what disagrees, and a
// resume refuses (exit 4) without writing a byte.
TEST(RunFile, DigestsAndCountersProveTheFile) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(6, 6))), b = s.write("b.ply", ply_ascii(grid(5, 5, 0.05, true)));
  const std::string good = s.path("good.h5");
  ASSERT_EQ(run_metro(a + " " + b + " -q -t -o " + good).code, 0);
  ASSERT_EQ(run_metro("query " + good + " region --box -1 -1 -1 2 2 2").code, 0);
  const std::string bytes = read_file(good);
  const EditCase cases[] = {
      {"a sample", [](const std::string& p) { edit_value(p, "/forward/samples/distance", 3, 0, 0.125); },
       " region --box -1 -1 -1 2 2 2", "chunk 0: its rows do not match its digest"},
      {"an accumulator",
       [](const std::string& p) { edit_value<std::int64_t>(p, "/forward/chunks/accumulator", 0, 2, 12345); },
       " summary", "chunk 0: its row of the chunk table does not match its digest"},
      {"the sample counter", [](const std::string& p) { edit_value<std::int64_t>(p, "/run/state", 3, 0, 17); },
       " summary", "the commit marker counts 17 samples"},
      {"complete, a side not done", [](const std::string& p) { edit_value<std::int64_t>(p, "/run/state", 9, 0, 0); },
       " summary", "marked complete while a side is not done"},
  };
  expect_refused(s, bytes, cases);
  // A partial run (its forward side not done, not complete) with an edited sample: the
  // resume checks every committed chunk before it writes, refuses, and leaves it alone.
  const std::string partial = s.write("p.h5", bytes);
  edit_value<std::int64_t>(partial, "/run/state", 0, 0, 0);
  edit_value<std::int64_t>(partial, "/run/state", 9, 0, 0);
  const RunResult ok = run_metro("query " + partial + " summary --partial");
  EXPECT_EQ(ok.code, 0) << ok.err;
  edit_value(partial, "/forward/samples/distance", 5, 0, -0.25);
  const std::string before = read_file(partial);
  const RunResult r = run_metro(a + " " + b + " -q -t -o " + partial + " --resume");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("its rows do not match its digest"), std::string::npos) << r.err;
  EXPECT_TRUE(read_file(partial) == before);
}

// What a side's finish writes is digested too (since 0.5): an edited per-face bound, a
// histogram count, a percentile, the vertices' maximum, the verify pair, the small faces'
// area, or a byte of the stored report is exit 2 naming it, from the query that reads it.
TEST(RunFile, FinishDigestsProveTheFile) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(6, 6))),
                    b = s.write("b.ply", ply_ascii(grid(5, 5, 0.05, true)));
  const std::string good = s.path("good.h5");
  ASSERT_EQ(run_metro(a + " " + b + " -q -t -o " + good).code, 0);
  for (const char* q : {" summary", " above 0 --possible"}) ASSERT_EQ(run_metro("query " + good + q).code, 0) << q;
  const std::string bytes = read_file(good);
  const EditCase cases[] = {
      {"a face's upper bound", [](const std::string& p) { edit_value(p, "/forward/faces/upper", 7, 0, 0.5); },
       " above 0 --possible", "forward: faces 0 to 71 do not match their digest"},
      {"a face's maximum", [](const std::string& p) { edit_value(p, "/forward/faces/max", 0, 0, 0.25); },
       " above 0 --possible", "forward: faces 0 to 71 do not match their digest"},
      {"a histogram count",
       [](const std::string& p) { edit_value<std::int64_t>(p, "/forward/histogram/counts", 3, 0, 99); }, " summary",
       "forward: the histogram does not match its digest"},
      {"a percentile", [](const std::string& p) { edit_value(p, "/forward/percentiles", 1, 0, 0.01); }, " summary",
       "forward: percentiles does not match its digest"},
      {"the vertices' maximum", [](const std::string& p) { edit_value(p, "/forward/vertices", 1, 0, 0.75); },
       " summary", "forward: vertices does not match its digest"},
      {"verify", [](const std::string& p) { edit_value(p, "/forward/verify", 0, 0, 5.0); }, " summary",
       "forward: verify does not match its digest"},
      {"small faces", [](const std::string& p) { edit_value(p, "/forward/small_faces", 0, 0, 0.5); }, " summary",
       "forward: small_faces does not match its digest"},
      {"the report", [](const std::string& p) { edit_value<std::int64_t>(p, "/run/report_digest", 0, 0, 1); },
       " summary", "/run/report does not match its digest"},
  };
  expect_refused(s, bytes, cases);
}

// One writer: a second run on the same -o while the first holds it exits 3 at once, naming
// the first's pid, and leaves the first's file alone; a query still reads it.
// A reader's blocks come from the columns that the check of their chunk against its digest
// read (RunFile::read_samples keeps them): blocks of 7,777 rows, which straddle the 80
// chunks of this run, give every column's rows as the file holds them, flags included.
TEST(RunFile, ReadSamplesGivesTheFilesRowsAcrossChunks) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  const Case c = bunny();
  const std::string path = s.path("r.h5");
  ASSERT_EQ(run_metro(c.a + " " + c.b + " -q -t -o " + path + " --memory-limit 32M --max-distance 0.0005").code, 0);
  std::map<std::string, std::string> raw = datasets_of(path);
  const auto run = RunFile::open_read(path);
  ASSERT_GT(run->chunks(Side::forward).size(), 10u);
  const std::uint64_t n = run->samples(Side::forward);
  const ColumnSet every = Column::position | Column::distance | Column::weight | Column::face | Column::raster | Column::flag;
  SampleColumns all, b;
  for (std::uint64_t first = 0; first < n; first += 7777) {
    const auto k = static_cast<std::size_t>(std::min<std::uint64_t>(7777, n - first));
    run->read_samples(Side::forward, first, k, b, every);
    ASSERT_EQ(b.distance.size(), k);
    all.append(b);
  }
  auto bytes = [](const auto& v) { return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof v[0]); };
  EXPECT_TRUE(bytes(all.position) == raw["forward/samples/position"]);
  EXPECT_TRUE(bytes(all.distance) == raw["forward/samples/distance"]);
  EXPECT_TRUE(bytes(all.weight) == raw["forward/samples/weight"]);
  EXPECT_TRUE(bytes(all.face) == raw["forward/samples/face"]);
  EXPECT_TRUE(bytes(all.raster) == raw["forward/samples/raster"]);
  ASSERT_FALSE(all.flag.empty());
  EXPECT_TRUE(bytes(all.flag) == raw["forward/samples/flag"]);
}

TEST(RunFile, SecondWriterIsRefused) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  Case c = bunny();
  const std::string run = s.path("r.h5");
  // The first run stops itself (SIGSTOP) at its second chunk, its first one committed.
  pid_t first = spawn_metro(c.args(run, s.path("1.json")), s.path("o1"), s.path("e1"), "STOP 2 forward: sampling");
  int status = 0;
  ASSERT_EQ(waitpid(first, &status, WUNTRACED), first);
  ASSERT_TRUE(WIFSTOPPED(status));
  const std::string before = read_file(run);
  for (const bool resume : {false, true}) {
    std::vector<std::string> args = c.args(run, s.path("2.json"));
    if (!resume) args.erase(std::find(args.begin(), args.end(), "--resume"));
    const int code = wait_exit(spawn_metro(args, s.path("o2"), s.path("e2")));
    const std::string err = read_file(s.path("e2"));
    EXPECT_EQ(code, 3) << err;
    EXPECT_NE(err.find("pid " + std::to_string(first)), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  }
  EXPECT_TRUE(read_file(run) == before);  // untouched
  RunResult q = run_metro("query " + run + " summary --partial");
  EXPECT_EQ(q.code, 0) << q.err;
  // The first goes on and completes.
  kill(first, SIGCONT);
  EXPECT_EQ(wait_exit(first), 0) << read_file(s.path("e1"));
  EXPECT_FALSE(file_exists(run + ".tmp"));
}
