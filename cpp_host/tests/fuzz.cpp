// A seeded mutation fuzzer of bpm-render's input files (issue 13): each case copies a shipped
// scene (its OBJ, MTL and camera file), mutates one to three of them (hostile numbers and
// indices, deleted, doubled, swapped or inserted lines, flipped bytes, truncation), and runs
// bpm-render on it as a child process with a small image. Every run must end in a finished
// image (exit 0, a PNG and a PFM, nothing on stderr) or in exactly one error line
// ("bpm-render: ...", exit 1 or 2), never in a signal, and within the time limit.
//
// Usage: bpm_host_fuzz BPM_RENDER SCENES_DIR WORK_DIR [--seed S] [--cases N] [--memory-cap-gib G]
// BPM_FUZZ_SEED in the environment overrides --seed. A failing case's files stay in WORK_DIR.
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

void write_file(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
}

std::vector<std::string> lines_of(const std::string& text) {
    std::vector<std::string> lines;
    std::istringstream ss(text);
    for (std::string l; std::getline(ss, l);) lines.push_back(l);
    return lines;
}

std::string join(const std::vector<std::string>& lines) {
    std::string out;
    for (const std::string& l : lines) out += l + "\n";
    return out;
}

// Values that broke or might break a loader or the renderer.
const char* const kHostileNumbers[] = {
    "nan", "-nan", "inf", "-inf", "1e39", "-1e39", "1e38", "3e38", "-3.4e38", "1e34", "1e20", "1e10",
    "-1e10", "1e-45", "0", "-0", "-1", "1e-30", "4294967297", "2147483648", "-2147483649", "99999999999999999999",
    "0x10", "1.5.5", "", "+", "-", "1e", "65537", "32768", "180", "0.0000001"};

const char* const kHostileLines[] = {
    "f 4294967297 2 3", "f 1 2", "f 0 1 2", "f -100 2 3", "f 1/2/3/4 2 3", "f 1 1 1", "f 1 2 3 4 5 6 7 8 9 10",
    "v nan 0 0", "v 1e39 0 0", "v 1e10 1e10 1e10", "vn 0 0 0", "vn nan 1 0", "mtllib missing.mtl", "mtllib /dev/zero",
    "mtllib .", "usemtl nothing", "usemtl", "o", "g", "s off", "newmtl", "newmtl light", "Ke 1e38 1e38 1e38",
    "Ke nan 1 1", "Kd -1 2 inf", "Ni -1", "Ni 0", "illum 99", "illum -1", "Pr 5", "Ns -3", "Tf 0 0 0",
    "bpm_interior nowhere", "bpm_interior vacuum", "position 1e38 0 0", "position nan 0 0", "look_at 278 273 -800",
    "up 0 0 0", "up 0 0 1", "vfov 180", "vfov 0", "vfov -5", "resolution 0 5", "resolution 100000 2",
    "resolution 1 1", "medium m sigma_a 1 1 1 sigma_s 3e38 1 1 g 0", "medium m sigma_a 0 0 0 sigma_s 0 0 0 g 1",
    "medium fog sigma_a 0 0 0 sigma_s 0 0 0 g 0", "ambient nowhere", "ambient vacuum", "position 0 0 0",
    "\t\t  ", "#", "\xff\xfe\x00garbage", "f", "v", "vt 1 2 3 4 5"};

struct Mutator {
    std::mt19937_64 rng;
    std::vector<std::string> log;

    size_t below(size_t n) { return n == 0 ? 0 : std::uniform_int_distribution<size_t>(0, n - 1)(rng); }
    template <size_t N>
    const char* pick(const char* const (&list)[N]) { return list[below(N)]; }

    std::string mutate(const std::string& name, const std::string& text) {
        std::vector<std::string> lines = lines_of(text);
        const int kind = static_cast<int>(below(8));
        const size_t at = below(lines.size() + 1);
        std::string what;
        switch (kind) {
        case 0:
        case 1: {  // a number token replaced by a hostile value
            for (int tries = 0; tries < 20 && !lines.empty(); ++tries) {
                std::string& l = lines[below(lines.size())];
                std::istringstream ss(l);
                std::vector<std::string> tok;
                for (std::string t; ss >> t;) tok.push_back(t);
                if (tok.size() < 2) continue;
                const size_t k = 1 + below(tok.size() - 1);
                const std::string v = pick(kHostileNumbers);
                what = "token '" + tok[k] + "' -> '" + v + "' in '" + l + "'";
                tok[k] = v;
                l.clear();
                for (size_t j = 0; j < tok.size(); ++j) l += (j ? " " : "") + tok[j];
                break;
            }
            break;
        }
        case 2:
            if (!lines.empty()) {
                const size_t k = below(lines.size());
                what = "deleted line " + std::to_string(k + 1);
                lines.erase(lines.begin() + static_cast<long>(k));
            }
            break;
        case 3:
            if (!lines.empty()) {
                const size_t k = below(lines.size());
                what = "doubled line " + std::to_string(k + 1);
                lines.insert(lines.begin() + static_cast<long>(k), lines[k]);
            }
            break;
        case 4:
            if (lines.size() > 1) {
                const size_t a = below(lines.size()), b = below(lines.size());
                what = "swapped lines " + std::to_string(a + 1) + " and " + std::to_string(b + 1);
                std::swap(lines[a], lines[b]);
            }
            break;
        case 5: {
            const std::string l = pick(kHostileLines);
            what = "inserted '" + l + "' at line " + std::to_string(at + 1);
            lines.insert(lines.begin() + static_cast<long>(at), l);
            break;
        }
        case 6: {  // flipped bytes
            std::string t = join(lines);
            if (t.empty()) break;
            const size_t k = below(t.size());
            t[k] = static_cast<char>(rng());
            what = "flipped byte " + std::to_string(k);
            log.push_back(name + ": " + what);
            return t;
        }
        default: {  // truncated
            std::string t = join(lines);
            const size_t k = below(t.size() + 1);
            what = "truncated at byte " + std::to_string(k);
            log.push_back(name + ": " + what);
            return t.substr(0, k);
        }
        }
        if (!what.empty()) log.push_back(name + ": " + what);
        return join(lines);
    }
};

struct Outcome {
    bool ok = true;
    std::string why;
};

// Runs `argv` with stderr to `err_path`; kills it after `timeout_s`.
int run_child(const std::vector<std::string>& args, const std::string& err_path, double timeout_s, double cap_gib,
              bool& timed_out) {
    pid_t pid = fork();
    if (pid == 0) {
        int fd = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        int null = open("/dev/null", O_WRONLY);
        if (fd < 0 || null < 0) _exit(127);
        dup2(fd, 2);
        dup2(null, 1);
        if (cap_gib > 0) {
            rlimit lim{};
            lim.rlim_cur = lim.rlim_max = static_cast<rlim_t>(cap_gib * double(1ull << 30));
            setrlimit(RLIMIT_AS, &lim);
        }
        std::vector<char*> argv;
        for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        execv(argv[0], argv.data());
        _exit(127);
    }
    const auto start = std::chrono::steady_clock::now();
    int status = 0;
    timed_out = false;
    for (;;) {
        pid_t r = waitpid(pid, &status, WNOHANG);
        if (r == pid) break;
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout_s) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
            timed_out = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return status;
}

bool non_empty(const std::string& path) {
    struct stat st {};
    return stat(path.c_str(), &st) == 0 && st.st_size > 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: bpm_host_fuzz BPM_RENDER SCENES_DIR WORK_DIR [--seed S] [--cases N] [--memory-cap-gib G]\n");
        return 2;
    }
    const std::string exe = argv[1], scenes = argv[2], work = argv[3];
    uint64_t seed = 1;
    int cases = 100;
    double cap_gib = 0.0, timeout_s = 60.0;
    for (int i = 4; i + 1 < argc; i += 2) {
        const std::string a = argv[i];
        if (a == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
        else if (a == "--cases") cases = std::atoi(argv[i + 1]);
        else if (a == "--memory-cap-gib") cap_gib = std::atof(argv[i + 1]);
        else if (a == "--timeout") timeout_s = std::atof(argv[i + 1]);
    }
    if (const char* s = std::getenv("BPM_FUZZ_SEED")) seed = std::strtoull(s, nullptr, 10);
    mkdir(work.c_str(), 0755);
    struct Base {
        std::string name, mtl;
    };
    const Base bases[] = {{"cornell_box", "cornell_box.mtl"}, {"cornell_fog", "cornell_box.mtl"}};
    int failures = 0, images = 0, refusals = 0;
    std::printf("fuzz: seed %llu, %d cases\n", static_cast<unsigned long long>(seed), cases);
    for (int c = 0; c < cases; ++c) {
        Mutator m{std::mt19937_64(seed * 1000003ull + static_cast<uint64_t>(c)), {}};
        const Base& base = bases[m.below(2)];
        const std::string dir = work + "/case" + std::to_string(c);
        mkdir(dir.c_str(), 0755);
        std::string files[3] = {base.name + ".obj", base.mtl, base.name + ".camera"};
        std::string text[3];
        for (int k = 0; k < 3; ++k) text[k] = read_file(scenes + "/" + files[k]);
        const int edits = 1 + static_cast<int>(m.below(3));
        for (int e = 0; e < edits; ++e) {
            const int k = static_cast<int>(m.below(3));
            text[k] = m.mutate(files[k], text[k]);
        }
        for (int k = 0; k < 3; ++k) write_file(dir + "/" + files[k], text[k]);
        const std::string png = dir + "/out.png", pfm = dir + "/out.pfm", err = dir + "/stderr";
        std::remove(png.c_str());
        std::remove(pfm.c_str());
        const bool photon = m.below(4) != 0;
        std::vector<std::string> args = {exe, dir + "/" + files[0], "--width", "8", "--height", "6", "--light-paths", "300",
                                         "--phases", "1", "--threads", "1", "-q", "-o", png,
                                         "--integrator", photon ? "photon" : "path"};
        bool timed_out = false;
        const int status = run_child(args, err, timeout_s, cap_gib, timed_out);
        const std::vector<std::string> err_lines = lines_of(read_file(err));
        Outcome o;
        if (timed_out) {
            o = {false, "timed out after " + std::to_string(timeout_s) + " s"};
        } else if (WIFSIGNALED(status)) {
            o = {false, std::string("killed by signal ") + strsignal(WTERMSIG(status))};
        } else if (WEXITSTATUS(status) == 0) {
            if (!non_empty(png) || !non_empty(pfm)) o = {false, "exit 0 without both images"};
            else if (!err_lines.empty()) o = {false, "exit 0 with output on stderr"};
            else ++images;
        } else if (WEXITSTATUS(status) != 1 && WEXITSTATUS(status) != 2) {
            o = {false, "exit status " + std::to_string(WEXITSTATUS(status))};
        } else if (err_lines.size() != 1 || err_lines[0].rfind("bpm-render: ", 0) != 0) {
            o = {false, std::to_string(err_lines.size()) + " lines on stderr"};
        } else {
            ++refusals;
        }
        if (!o.ok) {
            ++failures;
            std::printf("FAIL case %d (%s): %s; files kept in %s\n", c, base.name.c_str(), o.why.c_str(), dir.c_str());
            for (const std::string& l : m.log) std::printf("    %s\n", l.c_str());
            for (size_t k = 0; k < err_lines.size() && k < 8; ++k) std::printf("    stderr: %s\n", err_lines[k].c_str());
        } else {
            for (const std::string& f : {files[0], files[1], files[2], std::string("out.png"), std::string("out.pfm"),
                                         std::string("stderr")}) {
                std::remove((dir + "/" + f).c_str());
            }
            rmdir(dir.c_str());
        }
    }
    std::printf("fuzz: %d cases, %d images, %d refused with one line, %d failures\n", cases, images, refusals, failures);
    return failures == 0 ? 0 : 1;
}
