// expression: per-pixel maths over channels by name, one assignment per output channel:
//   "R = diffuse.R * 2 + (depth.Z > 10)"
// Formulas are muparser's language (operators, comparisons giving 0 or 1, ?:, sin, min, ...),
// evaluated in double per pixel. Every formula reads the input as it was, so assignments do not see
// each other's results; channels no assignment names pass through, and an assignment to a name the
// input lacks adds that channel. Formulas are parsed while the graph is validated, so an error
// names the node, the parameter, the assignment and the column before anything runs.
//
// Channel names become muparser variables by one rule (docs/graph-format.md): '.' is allowed in
// names, so "diffuse.R" is written as it is; any other character that is not a letter, digit or _
// becomes _, and a name starting with a digit gets a leading _. `frame` is the run's frame.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/error.h"
#include "core/json_reader.h"

#include <muParser.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <regex>
#include <set>

namespace prism::nodes {

namespace {

const char* kNameChars = "0123456789_.abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";

std::string variableName(const std::string& channel) {
  std::string v = channel;
  for (char& c : v)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.') c = '_';
  if (v.empty() || std::isdigit(static_cast<unsigned char>(v[0])) || v[0] == '.') v = "_" + v;
  return v;
}

// Why the token at `pos` of `formula` is a number muparser could not read, or empty: one beyond a
// double's range (1e400) is no number to muparser's reader, which then reports it (or "2.5e" of
// 2.5e+999) as an unknown variable.
std::string numberOutOfRange(const std::string& formula, size_t pos) {
  if (pos >= formula.size()) return {};
  const char first = formula[pos];
  if (!(std::isdigit(static_cast<unsigned char>(first)) || first == '.')) return {};
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(formula.c_str() + pos, &end);
  if (errno != ERANGE || !std::isinf(v)) return {};
  return "the number " + clipInput(formula.substr(pos, size_t(end - (formula.c_str() + pos)))) +
         " is out of range: beyond the largest double (about 1.8e308), in which formulas are evaluated";
}

// muparser's message without its own "at position N" (prism gives the column in the whole assignment).
std::string withoutPosition(const std::string& message) {
  static const std::regex position(R"(\s*(found\s+)?at\s+(expression\s+)?position\s+\d+\.?)");
  std::string m = std::regex_replace(message, position, "");
  while (!m.empty() && (m.back() == '.' || m.back() == ' ')) m.pop_back();
  return m;
}

// `frame` is the run's frame (prism run --frames; 1 in a single run, the frame a scene defaults to).
mu::Parser newParser(double frame) {
  mu::Parser p;
  p.DefineNameChars(kNameChars);
  p.DefineConst("frame", frame);
  return p;
}

struct Assignment {
  std::string target;         // the output channel
  std::string formula;        // what muparser parses
  size_t column = 0;          // 1-based column of the formula's first character in the parameter string
  std::vector<std::string> variables, channels;  // what it reads, as muparser names and as channels
};

// Compiled for one plan: the channels read, and per output either a copy or a formula.
struct Program {
  double frame = 1;
  std::vector<std::string> reads;
  struct Output {
    int copyFrom = -1;  // index in reads
    int formula = -1;   // index in formulas
  };
  std::vector<Output> outputs;
  struct Formula {
    std::string text;
    std::vector<std::string> variables;
    std::vector<size_t> slots;  // per variable, its index in reads
  };
  std::vector<Formula> formulas;
  std::vector<size_t> used;  // the reads some formula uses, each once

  // muparser's Parser keeps its evaluation stack inside, so each thread has its own, with its
  // variables bound to the thread's own values.
  struct PerThread {
    std::vector<double> values;  // per read channel
    std::vector<std::unique_ptr<mu::Parser>> parsers;
  };
  tbb::enumerable_thread_specific<std::unique_ptr<PerThread>> perThread;

  PerThread& local() {
    auto& t = perThread.local();
    if (!t) {
      t = std::make_unique<PerThread>();
      t->values.assign(reads.size(), 0.0);
      for (const auto& f : formulas) {
        auto p = std::make_unique<mu::Parser>(newParser(frame));
        for (size_t k = 0; k < f.variables.size(); ++k) p->DefineVar(f.variables[k], &t->values[f.slots[k]]);
        p->SetExpr(f.text);
        t->parsers.push_back(std::move(p));
      }
    }
    return *t;
  }

  void run(const float* const* in, float* const* out, size_t n) {
    PerThread& t = local();
    for (size_t c = 0; c < outputs.size(); ++c)
      if (outputs[c].copyFrom >= 0) std::copy(in[outputs[c].copyFrom], in[outputs[c].copyFrom] + n, out[c]);
    for (size_t i = 0; i < n; ++i) {
      for (size_t k : used) t.values[k] = in[k][i];
      for (size_t c = 0; c < outputs.size(); ++c)
        if (outputs[c].formula >= 0) out[c][i] = float(t.parsers[size_t(outputs[c].formula)]->Eval());
    }
  }
};

class Expression : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    frame_ = ctx.frame().value_or(1);
    const auto list = ctx.strings("expressions");
    if (list.empty()) ctx.fail("expressions", "expected at least one assignment such as \"R = diffuse.R * 2\"");
    texts_ = list;
    std::set<std::string> targets;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string& s = list[i];
      auto failHere = [&](size_t column, const std::string& message) { fail(ctx, i, column, message); };
      // muparser reads a control character as nothing at all ("R = 1\x01" was R = 1): refused, as
      // text pasted from elsewhere may carry one the author never saw.
      for (size_t k = 0; k < s.size(); ++k)
        if (const unsigned char c = static_cast<unsigned char>(s[k]); c < 0x20 || c == 0x7f) {
          char code[8];
          std::snprintf(code, sizeof code, "U+%04X", unsigned(c));
          failHere(k + 1, std::string("control character ") + code + "; expected plain text (letters, digits, "
                                                                     "operators, spaces)");
        }
      const auto eq = s.find('=');
      if (eq == std::string::npos) failHere(1, "expected 'channel = formula'");
      Assignment a;
      a.target = trim(s.substr(0, eq));
      a.formula = s.substr(eq + 1);
      a.column = eq + 2;
      if (a.target.empty() || a.target.front() == '.' || a.target.back() == '.')
        failHere(1, "expected a channel name such as R or layer.R before '='");
      if (trim(a.formula).empty()) failHere(eq + 1, "expected a formula after '='");
      // muparser would take a further '=' as assigning to a variable: one assignment per string.
      for (size_t k = 0; k < a.formula.size(); ++k) {
        if (a.formula[k] != '=') continue;
        const char before = k ? a.formula[k - 1] : s[eq];
        const char after = k + 1 < a.formula.size() ? a.formula[k + 1] : '\0';
        const bool comparison = after == '=' || before == '=' || before == '<' || before == '>' || before == '!';
        if (!comparison || (k == 0 && after != '='))
          failHere(a.column + k, "'=' assigns; write one assignment per string (== compares)");
      }
      if (!targets.insert(a.target).second) failHere(1, "channel '" + clipInput(a.target) + "' is assigned twice");
      assignments_.push_back(std::move(a));
    }
  }

  // The frame is part of what a formula computes; two frames' results are not interchangeable.
  std::string hashExtra() const override { return "frame " + std::to_string(frame_); }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    inputChannels_ = in[0].channels;
    // Every input channel under its variable name; a name two channels map to is left undefined
    // and reported if a formula uses it.
    std::map<std::string, std::vector<std::string>> byVariable;
    for (const auto& c : inputChannels_) byVariable[variableName(c)].push_back(c);
    for (size_t i = 0; i < assignments_.size(); ++i) {
      Assignment& a = assignments_[i];
      mu::Parser p = newParser(frame_);
      double dummy = 0;
      std::map<std::string, std::string> channelOf;
      for (const auto& [v, channels] : byVariable) {
        if (channels.size() != 1) continue;
        try {
          p.DefineVar(v, &dummy);
          channelOf[v] = channels[0];
        } catch (const mu::Parser::exception_type&) {
          // A channel named like one of muparser's functions or constants cannot be a variable.
        }
      }
      try {
        p.SetExpr(a.formula);
        p.Eval();
        if (p.GetNumResults() != 1) throw mu::ParserError("expected one value, got a list separated by ','");
      } catch (const mu::Parser::exception_type& e) {
        const size_t column = a.column + size_t(std::max(0, int(e.GetPos())));
        std::string why;
        if (e.GetCode() == mu::ecUNASSIGNABLE_TOKEN) {
          const std::string token = e.GetToken();
          auto it = byVariable.find(token);
          if (const std::string range = numberOutOfRange(a.formula, size_t(std::max(0, int(e.GetPos()))));
              !range.empty())
            why = range;
          else if (it != byVariable.end() && it->second.size() > 1)
            why = "'" + clipInput(token) + "' stands for several channels (" + describeChannels(it->second) +
                  "); rename them with shuffle";
          else
            why = "no channel '" + clipInput(token) + "' in " + ctx.inputLabel(0) + " (it has " + describeChannels(inputChannels_) +
                  "; other characters than letters, digits, _ and . are written _)";
        } else {
          why = withoutPosition(e.GetMsg());
        }
        fail(ctx, i, column, why);
      }
      a.variables.clear();
      a.channels.clear();
      for (const auto& kv : p.GetUsedVar()) {
        a.variables.push_back(kv.first);
        a.channels.push_back(channelOf.at(kv.first));
      }
    }
    graph::Layout out = in[0];
    for (const auto& a : assignments_)
      if (!out.has(a.target)) out.channels.push_back(a.target);
    return out;
  }

  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    auto program = std::make_shared<Program>();
    program->frame = frame_;
    auto slot = [&](const std::string& channel) {
      auto it = std::find(program->reads.begin(), program->reads.end(), channel);
      if (it != program->reads.end()) return size_t(it - program->reads.begin());
      program->reads.push_back(channel);
      return program->reads.size() - 1;
    };
    for (const auto& c : out) {
      Program::Output o;
      auto a = std::find_if(assignments_.begin(), assignments_.end(), [&](const Assignment& x) { return x.target == c; });
      if (a == assignments_.end()) {
        o.copyFrom = int(slot(c));
      } else {
        Program::Formula f{a->formula, a->variables, {}};
        for (const auto& ch : a->channels) f.slots.push_back(slot(ch));
        o.formula = int(program->formulas.size());
        program->formulas.push_back(std::move(f));
      }
      program->outputs.push_back(o);
    }
    auto& used = program->used;
    for (const auto& f : program->formulas) used.insert(used.end(), f.slots.begin(), f.slots.end());
    std::sort(used.begin(), used.end());
    used.erase(std::unique(used.begin(), used.end()), used.end());
    graph::PixelPlan p;
    p.reads = {program->reads};
    p.kernel = [program](const float* const* in, float* const* o, size_t n) { program->run(in, o, n); };
    return p;
  }

 private:
  static std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  }
  // "<file>: node 'e': parameter 'expressions'[1]: column 16: ... in "R = a +* 2"": the column
  // counts from 1 in that string, and a position past its end (a missing parenthesis) is its end.
  [[noreturn]] void fail(const graph::NodeContext& ctx, size_t index, size_t column, const std::string& why) const {
    const std::string& text = texts_[index];
    column = std::min(column, text.size() + 1);
    throw Error(ctx.where() + ": parameter 'expressions'[" + std::to_string(index) + "]: column " +
                std::to_string(column) + ": " + why + " in " + nlohmann::json(clipInput(text)).dump());
  }

  std::vector<std::string> texts_, inputChannels_;
  double frame_ = 1;
  std::vector<Assignment> assignments_;
};

}  // namespace

graph::OpSpec expressionOp() {
  return {"expression", "per-pixel maths over channels by name (muparser): \"R = diffuse.R * 2 + (depth.Z > 10)\"",
          {{"input", graph::InputArity::One, "the image whose channels the formulas read"}},
          {{"expressions", graph::ParamType::Strings, nullptr,
            "one \"channel = formula\" per output channel; formulas read the input, other channels pass through"}},
          [] { return std::make_unique<Expression>(); }};
}

}  // namespace prism::nodes
