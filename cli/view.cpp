// `prism view GRAPH`: the graph and its images in the browser (viewer/, docs/view.md).
#include "cli/commands.h"

#include "core/error.h"
#include "core/memory.h"
#include "nodes/nodes.h"
#include "viewer/server.h"
#include "viewer/session.h"

#include <malloc.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <pthread.h>
#include <thread>
#include <unistd.h>

namespace prism::cli {

namespace {

struct ViewArgs {
  std::string graph, outDir = "out";
  std::vector<std::string> sets;
  int port = 0;
  bool open = false;
};

int runView(const ViewArgs& a) {
  // SIGINT and SIGTERM are taken by one thread with sigwait, which then stops the server from
  // ordinary code: httplib's stop() is not safe to call from a signal handler. Blocked before any
  // thread starts, so every thread inherits the mask and none is interrupted mid-request.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  // Every edit of a drag allocates the same few planes again (the node's result, the picture, the
  // answer), and on this kind of VM each first touch of a page costs about 8 us (core/plane.h).
  // So buffers up to 32 MB (a 1080p plane is 8 MB) come from the heap, and the heap is not handed
  // back to the kernel: a freed plane's pages are the next edit's, mapped already (docs/view.md).
  // One arena: each request runs on whichever of the server's threads is free, and a plane freed in
  // one thread's arena would not be found by the next request's.
  mallopt(M_ARENA_MAX, 1);
  reuseFreedMemory(uint64_t(1) << 30);
  view::Session session(a.graph, nodes::builtinOps(), a.sets, a.outDir);
  const char* web = std::getenv("PRISM_VIEWER_WEB");
  view::Server server(session, web && *web ? web : PRISM_VIEWER_WEB_DIR);
  server.bind(a.port);
  std::printf("prism view: %s\n", server.url().c_str());
  std::fflush(stdout);
  // The browser opener is not waited for; ignoring SIGCHLD lets the kernel reap it.
  if (a.open) std::signal(SIGCHLD, SIG_IGN);
  if (a.open && fork() == 0) {
    execlp("xdg-open", "xdg-open", server.url().c_str(), nullptr);
    _exit(127);
  }
  std::thread waiter([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    std::fprintf(stderr, "prism view: stopping\n");
    server.stop();
  });
  server.run();
  // run() also returns when the server fails; the waiter must not outlive it either way.
  pthread_kill(waiter.native_handle(), SIGTERM);
  waiter.join();
  return 0;
}

}  // namespace

void addViewCommand(CLI::App& app) {
  auto a = std::make_shared<ViewArgs>();
  CLI::App* c = app.add_subcommand("view", "Serve a graph and its images to a browser on 127.0.0.1 (docs/view.md)");
  c->add_option("graph", a->graph, "graph JSON file")->required();
  c->add_option("--port", a->port, "port on 127.0.0.1 (default: any free one)")->check(CLI::Range(0, 65535));
  c->add_flag("--open", a->open, "open the printed URL with xdg-open");
  c->add_option("--set", a->sets, "override a parameter: node.param=value, kept by Save; repeatable");
  c->add_option("--out-dir", a->outDir, "folder for relative output names, as for prism run (default: out)");
  registerAction(c, [a] { return runView(*a); });
}

}  // namespace prism::cli
