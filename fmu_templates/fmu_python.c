/*
 * Which Python the loader starts in a host without one (see fmu_loader.c): the first of
 *   1. the exporting environment (resources/libpython.txt, pythonhome.txt, pythonpath.txt), if
 *      its libpython is still there and numpy and scipy are still in its paths;
 *   2. the interpreter named by $ROM2FMU_PYTHON (a python executable);
 *   3. the first python3, then python, on the host's PATH;
 * that imports numpy and scipy and has a shared libpython. Candidates 2 and 3 are asked by
 * running them once, isolated (-I: no PYTHONPATH, PYTHONHOME or user site of the host), with a
 * short script that prints their libpython, home and the folders numpy and scipy come from.
 * When none will do, the message lists what each candidate lacked and what to install.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmu_loader.h"

extern char **environ;

/* Printed by a candidate: "ok", then its libpython, its home, its paths; or "no" and what it lacks. */
static const char PROBE[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "lack, where = [], []\n"
    "for name in ('numpy', 'scipy'):\n"
    "    try:\n"
    "        where.append(os.path.dirname(os.path.dirname(__import__(name).__file__)))\n"
    "    except Exception as err:\n"
    "        lack.append(f'{name} ({type(err).__name__}: {err})')\n"
    "names = [n for n in (v('INSTSONAME'), v('LDLIBRARY')) if n and '.so' in n]\n"
    "libs = [p for p in (os.path.join(v('LIBDIR') or '', n) for n in names) if os.path.isfile(p)]\n"
    "if not libs: lack.append('a shared libpython (it is statically linked)')\n"
    "if sys.version_info < (3, 10): lack.append('Python >= 3.10')\n"
    "paths = dict.fromkeys(where + [sysconfig.get_paths()[k] for k in ('purelib', 'platlib')])\n"
    "print('\\n'.join(['no', ' and '.join(lack)] if lack else\n"
    "                ['ok', libs[0], sys.base_prefix, os.pathsep.join(paths)]))\n";

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* Is package/__init__.py in one of the colon-separated folders? */
static int has_package(const char *folders, const char *package)
{
    char path[MAX_PATH_LEN];
    const char *p = folders;
    while (*p) {
        size_t n = strcspn(p, ":");
        snprintf(path, sizeof path, "%.*s/%s/__init__.py", (int)n, p, package);
        if (is_file(path)) return 1;
        p += n + (p[n] == ':');
    }
    return 0;
}

static void append(char *text, size_t size, const char *format, const char *a, const char *b)
{
    size_t used = strlen(text);
    if (used + 1 < size) snprintf(text + used, size - used, format, a, b);
}

static int exporting_environment(const char *resources, PythonChoice *choice, char *why, size_t size)
{
    if (!read_line(resources, "libpython.txt", choice->libpython, sizeof choice->libpython)) {
        append(why, size, "%s%s", "the exporting environment: no resources/libpython.txt", "");
        return 0;
    }
    if (!read_line(resources, "pythonhome.txt", choice->home, sizeof choice->home)) choice->home[0] = '\0';
    if (!read_line(resources, "pythonpath.txt", choice->path, sizeof choice->path)) choice->path[0] = '\0';
    if (!is_file(choice->libpython))
        append(why, size, "the exporting environment: its libpython %s is gone%s", choice->libpython, "");
    else if (!has_package(choice->path, "numpy") || !has_package(choice->path, "scipy"))
        append(why, size, "the exporting environment: numpy or scipy is no longer in %s%s", choice->path, "");
    else
        return 1;
    return 0;
}

/* Run `python -I -c PROBE` (PATH searched when python has no slash); 1 with its answer in choice. */
static int ask(const char *python, const char *label, PythonChoice *choice, char *why, size_t size)
{
    char *argv[] = {(char *)python, "-I", "-c", (char *)PROBE, NULL};
    char out[3 * MAX_PATH_LEN + 64], *lines[5] = {0};
    int pipe_fd[2], status = 0, n_lines = 0;
    size_t used = 0;
    ssize_t got;
    pid_t pid;
    posix_spawn_file_actions_t actions;
    if (pipe2(pipe_fd, O_CLOEXEC) != 0) {
        append(why, size, "; %s: cannot make a pipe (%s)", label, strerror(errno));
        return 0;
    }
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipe_fd[1], 1);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    status = posix_spawnp(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(pipe_fd[1]);
    if (status != 0) {
        close(pipe_fd[0]);
        append(why, size, "; %s: cannot run it (%s)", label, strerror(status));
        return 0;
    }
    while (used + 1 < sizeof out && (got = read(pipe_fd[0], out + used, sizeof out - 1 - used)) != 0) {
        if (got < 0 && errno == EINTR) continue;
        if (got < 0) break;
        used += (size_t)got;
    }
    out[used] = '\0';
    close(pipe_fd[0]);
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    for (char *p = strtok(out, "\n"); p != NULL && n_lines < 5; p = strtok(NULL, "\n")) lines[n_lines++] = p;
    if (n_lines >= 4 && strcmp(lines[0], "ok") == 0) {
        snprintf(choice->libpython, sizeof choice->libpython, "%s", lines[1]);
        snprintf(choice->home, sizeof choice->home, "%s", lines[2]);
        snprintf(choice->path, sizeof choice->path, "%s", lines[3]);
        return 1;
    }
    if (n_lines >= 2 && strcmp(lines[0], "no") == 0)
        append(why, size, "; %s: lacks %s", label, lines[1]);
    else
        append(why, size, "; %s: not a working Python 3 (%s)", label,
               WIFEXITED(status) ? "no answer to the probe" : "killed by a signal");
    return 0;
}

int choose_python(const char *resources, PythonChoice *choice, char *error, size_t error_size)
{
    char why[3 * MAX_PATH_LEN] = "", label[MAX_PATH_LEN + 32];
    const char *named = getenv("ROM2FMU_PYTHON");
    if (exporting_environment(resources, choice, why, sizeof why)) return 1;
    if (named != NULL && named[0] != '\0') {
        snprintf(label, sizeof label, "ROM2FMU_PYTHON=%s", named);
        if (ask(named, label, choice, why, sizeof why)) return 1;
    } else {
        append(why, sizeof why, "; ROM2FMU_PYTHON is not set%s%s", "", "");
    }
    if (ask("python3", "python3 on PATH", choice, why, sizeof why)) return 1;
    if (ask("python", "python on PATH", choice, why, sizeof why)) return 1;
    snprintf(error, error_size,
             "fmi2Instantiate: no Python with numpy and scipy for this FMU: install them into a Python >= 3.10 with "
             "a shared libpython (python3 -m pip install numpy scipy) and put that python3 on PATH or set "
             "ROM2FMU_PYTHON=/path/to/python; looked at %s", why);
    return 0;
}
