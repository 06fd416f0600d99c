#include "core/mesh/pickle_reader.h"

#include "core/mesh/str_cat.h"

#include <charconv>
#include <cstring>
#include <unordered_map>

namespace autorig::mesh {

class PickleMachine {
 public:
  static constexpr std::size_t kMaxNodes = std::size_t{1} << 20;

  PickleMachine(std::string_view in, std::string_view what, Pickle& out) : in_(in), what_(what), out_(out) {}

  absl::Status run() {
    while (true) {
      if (at_ >= in_.size()) return err("ends without STOP (truncated)");
      // Each opcode makes at most one node; object arrays in .npz files are small.
      if (out_.arena_.size() >= kMaxNodes) return err(str_cat("more than ", kMaxNodes, " values"));
      // DUP, GET and MARK push without making a node, PUT stores one: bounded the same way.
      if (stack_.size() + marks_.size() >= kMaxNodes) return err(str_cat("a stack deeper than ", kMaxNodes));
      if (memo_.size() >= kMaxNodes) return err(str_cat("more than ", kMaxNodes, " memo entries"));
      const auto op = static_cast<unsigned char>(in_[at_++]);
      if (auto st = step(op); !st.ok()) return st;
      if (stopped_) return absl::OkStatus();
    }
  }

 private:
  using Kind = PickleNode::Kind;

  absl::Status err(std::string_view msg) const {
    return absl::InvalidArgumentError(str_cat(what_, ": pickle: ", msg, " (at byte ", at_, ")"));
  }
  PickleNode* make(Kind k) {
    out_.arena_.push_back(std::make_unique<PickleNode>());
    out_.arena_.back()->kind = k;
    return out_.arena_.back().get();
  }
  bool take(std::size_t n, std::string_view& out) {
    if (n > in_.size() - at_) return false;
    out = in_.substr(at_, n);
    at_ += n;
    return true;
  }
  bool take_le(int n, std::uint64_t& v) {
    std::string_view b;
    if (!take(static_cast<std::size_t>(n), b)) return false;
    v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(b[static_cast<std::size_t>(i)])) << (8 * i);
    return true;
  }
  bool take_line(std::string_view& line) {
    const std::size_t nl = in_.find('\n', at_);
    if (nl == std::string_view::npos) return false;
    line = in_.substr(at_, nl - at_);
    at_ = nl + 1;
    return true;
  }
  absl::StatusOr<PickleNode*> pop() {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) return err("stack underflow");
    PickleNode* n = stack_.back();
    stack_.pop_back();
    return n;
  }
  absl::StatusOr<std::vector<PickleNode*>> pop_mark() {
    if (marks_.empty()) return err("no MARK");
    const std::size_t m = marks_.back();
    marks_.pop_back();
    std::vector<PickleNode*> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }
  absl::Status push_string(Kind k, std::size_t n) {
    std::string_view b;
    if (!take(n, b)) return err("string runs past the end");
    PickleNode* node = make(k);
    node->s.assign(b);
    stack_.push_back(node);
    return absl::OkStatus();
  }
  absl::Status push_int(std::int64_t v) {
    PickleNode* node = make(Kind::kInt);
    node->i = v;
    stack_.push_back(node);
    return absl::OkStatus();
  }
  absl::Status push_long(std::size_t nbytes) {
    if (nbytes > 8) return err("integer wider than 64 bits");
    std::uint64_t v = 0;
    if (!take_le(static_cast<int>(nbytes), v)) return err("integer runs past the end");
    if (nbytes > 0 && nbytes < 8 && (v >> (8 * nbytes - 1)) & 1) v |= ~std::uint64_t{0} << (8 * nbytes);  // sign
    return push_int(static_cast<std::int64_t>(v));
  }
  absl::Status tuple_of(std::size_t n) {
    if (stack_.size() < n || (!marks_.empty() && stack_.size() - n < marks_.back())) return err("stack underflow");
    PickleNode* t = make(Kind::kTuple);
    t->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
    stack_.resize(stack_.size() - n);
    stack_.push_back(t);
    return absl::OkStatus();
  }
  absl::Status pair(Kind k) {  // pops b, a; pushes k{a, b}
    auto b = pop();
    if (!b.ok()) return b.status();
    auto a = pop();
    if (!a.ok()) return a.status();
    PickleNode* n = make(k);
    n->items = {*a, *b};
    stack_.push_back(n);
    return absl::OkStatus();
  }
  absl::Status extend(Kind container, std::vector<PickleNode*> items) {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) return err("nothing to append to");
    PickleNode* c = stack_.back();
    if (c->kind != container) return err("APPEND/SETITEM target has the wrong type");
    if (container == Kind::kDict && items.size() % 2 != 0) return err("odd number of dict items");
    c->items.insert(c->items.end(), items.begin(), items.end());
    return absl::OkStatus();
  }
  absl::Status memo_put(std::uint64_t key) {
    if (stack_.empty()) return err("PUT on an empty stack");
    memo_[key] = stack_.back();
    return absl::OkStatus();
  }
  absl::Status memo_get(std::uint64_t key) {
    const auto it = memo_.find(key);
    if (it == memo_.end()) return err(str_cat("memo key ", key, " was never stored"));
    stack_.push_back(it->second);
    return absl::OkStatus();
  }
  absl::Status decimal_int(std::string_view line, std::int64_t& v) {
    if (!line.empty() && line.back() == 'L') line.remove_suffix(1);
    const auto [p, ec] = std::from_chars(line.data(), line.data() + line.size(), v);
    if (ec != std::errc() || p != line.data() + line.size()) return err("malformed decimal integer");
    return absl::OkStatus();
  }

  absl::Status step(unsigned char op) {
    std::uint64_t n = 0;
    std::string_view line;
    switch (op) {
      case 0x80:  // PROTO
        return take_le(1, n) ? absl::OkStatus() : err("truncated PROTO");
      case 0x95:  // FRAME
        return take_le(8, n) ? absl::OkStatus() : err("truncated FRAME");
      case '.':  // STOP
        if (stack_.empty()) return err("STOP with an empty stack");
        out_.root_ = stack_.back();
        stopped_ = true;
        return absl::OkStatus();
      case '(': marks_.push_back(stack_.size()); return absl::OkStatus();
      case '0': return pop().status();
      case '1': return pop_mark().status();
      case '2':
        if (stack_.empty()) return err("DUP on an empty stack");
        stack_.push_back(stack_.back());
        return absl::OkStatus();
      case 'N': stack_.push_back(make(Kind::kNone)); return absl::OkStatus();
      case 0x88: case 0x89: {
        PickleNode* b = make(Kind::kBool);
        b->i = op == 0x88;
        stack_.push_back(b);
        return absl::OkStatus();
      }
      case 'K': return take_le(1, n) ? push_int(static_cast<std::int64_t>(n)) : err("truncated BININT1");
      case 'M': return take_le(2, n) ? push_int(static_cast<std::int64_t>(n)) : err("truncated BININT2");
      case 'J': return take_le(4, n) ? push_int(static_cast<std::int32_t>(static_cast<std::uint32_t>(n))) : err("truncated BININT");
      case 0x8a: return take_le(1, n) ? push_long(n) : err("truncated LONG1");
      case 0x8b: return take_le(4, n) ? push_long(n) : err("truncated LONG4");
      case 'I': case 'L': {
        if (!take_line(line)) return err("unterminated INT");
        if (op == 'I' && (line == "00" || line == "01")) {
          PickleNode* b = make(Kind::kBool);
          b->i = line == "01";
          stack_.push_back(b);
          return absl::OkStatus();
        }
        std::int64_t v = 0;
        if (auto st = decimal_int(line, v); !st.ok()) return st;
        return push_int(v);
      }
      case 'G': {
        std::string_view b;
        if (!take(8, b)) return err("truncated BINFLOAT");
        std::uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits = (bits << 8) | static_cast<unsigned char>(b[static_cast<std::size_t>(i)]);  // big-endian
        PickleNode* f = make(Kind::kFloat);
        std::memcpy(&f->f, &bits, 8);
        stack_.push_back(f);
        return absl::OkStatus();
      }
      case 0x8c: return take_le(1, n) ? push_string(Kind::kString, n) : err("truncated SHORT_BINUNICODE");
      case 'X': return take_le(4, n) ? push_string(Kind::kString, n) : err("truncated BINUNICODE");
      case 0x8d: return take_le(8, n) ? push_string(Kind::kString, n) : err("truncated BINUNICODE8");
      case 'U': return take_le(1, n) ? push_string(Kind::kBytes, n) : err("truncated SHORT_BINSTRING");
      case 'T': return take_le(4, n) ? push_string(Kind::kBytes, n) : err("truncated BINSTRING");
      case 'C': return take_le(1, n) ? push_string(Kind::kBytes, n) : err("truncated SHORT_BINBYTES");
      case 'B': return take_le(4, n) ? push_string(Kind::kBytes, n) : err("truncated BINBYTES");
      case 0x8e: return take_le(8, n) ? push_string(Kind::kBytes, n) : err("truncated BINBYTES8");
      case ')': return tuple_of(0);
      case 0x85: return tuple_of(1);
      case 0x86: return tuple_of(2);
      case 0x87: return tuple_of(3);
      case 't': {
        auto items = pop_mark();
        if (!items.ok()) return items.status();
        PickleNode* t = make(Kind::kTuple);
        t->items = std::move(*items);
        stack_.push_back(t);
        return absl::OkStatus();
      }
      case ']': case 'l': case '}': case 'd': case 0x8f: {  // EMPTY_LIST LIST EMPTY_DICT DICT EMPTY_SET
        PickleNode* c = make(op == '}' || op == 'd' ? Kind::kDict : Kind::kList);
        if (op == 'l' || op == 'd') {
          auto items = pop_mark();
          if (!items.ok()) return items.status();
          if (op == 'd' && items->size() % 2 != 0) return err("odd number of dict items");
          c->items = std::move(*items);
        }
        stack_.push_back(c);
        return absl::OkStatus();
      }
      case 'a': {
        auto v = pop();
        if (!v.ok()) return v.status();
        return extend(Kind::kList, {*v});
      }
      case 's': {
        auto v = pop();
        if (!v.ok()) return v.status();
        auto k = pop();
        if (!k.ok()) return k.status();
        return extend(Kind::kDict, {*k, *v});
      }
      case 'e': case 0x90: case 'u': {  // APPENDS ADDITEMS SETITEMS
        auto items = pop_mark();
        if (!items.ok()) return items.status();
        return extend(op == 'u' ? Kind::kDict : Kind::kList, std::move(*items));
      }
      case 'c': {  // GLOBAL "module\nname\n"
        std::string_view mod, name;
        if (!take_line(mod) || !take_line(name)) return err("unterminated GLOBAL");
        PickleNode* g = make(Kind::kGlobal);
        g->s = str_cat(mod, "\n", name);
        stack_.push_back(g);
        return absl::OkStatus();
      }
      case 0x93: {  // STACK_GLOBAL
        auto name = pop();
        if (!name.ok()) return name.status();
        auto mod = pop();
        if (!mod.ok()) return mod.status();
        if ((*mod)->kind != Kind::kString || (*name)->kind != Kind::kString) return err("STACK_GLOBAL needs two strings");
        PickleNode* g = make(Kind::kGlobal);
        g->s = str_cat((*mod)->s, "\n", (*name)->s);
        stack_.push_back(g);
        return absl::OkStatus();
      }
      case 'R': case 0x81: return pair(Kind::kReduce);  // REDUCE, NEWOBJ: callable/cls, args
      case 'b': return pair(Kind::kBuild);
      case 'q': return take_le(1, n) ? memo_put(n) : err("truncated BINPUT");
      case 'r': return take_le(4, n) ? memo_put(n) : err("truncated LONG_BINPUT");
      case 0x94: return memo_put(memo_.size());
      case 'h': return take_le(1, n) ? memo_get(n) : err("truncated BINGET");
      case 'j': return take_le(4, n) ? memo_get(n) : err("truncated LONG_BINGET");
      case 'p': case 'g': {
        if (!take_line(line)) return err("unterminated PUT/GET");
        std::int64_t key = 0;
        if (auto st = decimal_int(line, key); !st.ok()) return st;
        return op == 'p' ? memo_put(static_cast<std::uint64_t>(key)) : memo_get(static_cast<std::uint64_t>(key));
      }
      default:
        return err(str_cat("opcode 0x", std::hex, int{op}, " is not supported"));
    }
  }

  std::string_view in_;
  std::string_view what_;
  Pickle& out_;
  std::size_t at_ = 0;
  bool stopped_ = false;
  std::vector<PickleNode*> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, PickleNode*> memo_;
};

absl::StatusOr<Pickle> Pickle::parse(std::string_view bytes, std::string_view what) {
  Pickle p;
  PickleMachine vm(bytes, what, p);
  if (auto st = vm.run(); !st.ok()) return st;
  return p;
}

}  // namespace autorig::mesh
