// Types from discovery: a tree built from a complete TypeObject, written out as self-contained
// OMG IDL and used to decode XCDR1 samples into JSON.
#include "observe_types.hpp"

#include <fastrtps/types/TypeIdentifier.h>
#include <fastrtps/types/TypeObjectFactory.h>
#include <fastrtps/utils/md5.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include "fovea/msg/type_support.hpp"

namespace fovea::observe {

namespace types = eprosima::fastrtps::types;

namespace detail {
namespace {

// ---------------------------------------------------------------------------------------------
// The type tree.
enum class Kind {
  kBool, kChar, kOctet, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kFloat32, kFloat64,
  kFloat128, kString, kStruct, kEnum, kArray, kSequence
};

struct Node;
using NodePtr = std::shared_ptr<const Node>;

struct Member {
  std::string name;
  NodePtr type;
  bool key = false;
};

struct Node {
  Kind kind = Kind::kOctet;
  std::string name;                   // struct or enum: fully qualified ("a::b::T")
  std::vector<Member> members;        // struct
  NodePtr base;                       // struct: inherited members first (may be null)
  std::vector<std::pair<std::string, std::int32_t>> literals;  // enum
  std::vector<std::uint32_t> dims;    // array
  std::uint32_t bound = 0;            // sequence or string; 0 = unbounded
  NodePtr element;                    // array or sequence
};

bool is_primitive(Kind k) { return k <= Kind::kFloat128; }

std::size_t primitive_size(Kind k) {
  switch (k) {
    case Kind::kBool: case Kind::kChar: case Kind::kOctet: return 1;
    case Kind::kInt16: case Kind::kUInt16: return 2;
    case Kind::kInt32: case Kind::kUInt32: case Kind::kFloat32: return 4;
    case Kind::kInt64: case Kind::kUInt64: case Kind::kFloat64: return 8;
    case Kind::kFloat128: return 16;
    default: return 4;  // enums travel as 32-bit
  }
}
// XCDR1 aligns a primitive to its size, at most 8.
std::size_t primitive_align(Kind k) { return std::min<std::size_t>(primitive_size(k), 8); }

const char* idl_primitive(Kind k) {
  switch (k) {
    case Kind::kBool: return "boolean";
    case Kind::kChar: return "char";
    case Kind::kOctet: return "octet";
    case Kind::kInt16: return "short";
    case Kind::kUInt16: return "unsigned short";
    case Kind::kInt32: return "long";
    case Kind::kUInt32: return "unsigned long";
    case Kind::kInt64: return "long long";
    case Kind::kUInt64: return "unsigned long long";
    case Kind::kFloat32: return "float";
    case Kind::kFloat64: return "double";
    case Kind::kFloat128: return "long double";
    default: return "?";
  }
}

// ---------------------------------------------------------------------------------------------
// From TypeObjects to the tree.
class Builder {
 public:
  // Throws std::runtime_error naming what is missing or unsupported.
  NodePtr from_identifier(const types::TypeIdentifier& id) {
    auto node = std::make_shared<Node>();
    switch (id._d()) {
      case types::TK_BOOLEAN: node->kind = Kind::kBool; return node;
      case types::TK_BYTE: node->kind = Kind::kOctet; return node;
      case types::TK_CHAR8: node->kind = Kind::kChar; return node;
      case types::TK_INT16: node->kind = Kind::kInt16; return node;
      case types::TK_UINT16: node->kind = Kind::kUInt16; return node;
      case types::TK_INT32: node->kind = Kind::kInt32; return node;
      case types::TK_UINT32: node->kind = Kind::kUInt32; return node;
      case types::TK_INT64: node->kind = Kind::kInt64; return node;
      case types::TK_UINT64: node->kind = Kind::kUInt64; return node;
      case types::TK_FLOAT32: node->kind = Kind::kFloat32; return node;
      case types::TK_FLOAT64: node->kind = Kind::kFloat64; return node;
      case types::TK_FLOAT128: node->kind = Kind::kFloat128; return node;
      case types::TI_STRING8_SMALL:
        node->kind = Kind::kString;
        node->bound = id.string_sdefn().bound();
        return node;
      case types::TI_STRING8_LARGE:
        node->kind = Kind::kString;
        node->bound = id.string_ldefn().bound();
        return node;
      case types::TI_PLAIN_SEQUENCE_SMALL:
        node->kind = Kind::kSequence;
        node->bound = id.seq_sdefn().bound();
        node->element = from_identifier(*id.seq_sdefn().element_identifier());
        return node;
      case types::TI_PLAIN_SEQUENCE_LARGE:
        node->kind = Kind::kSequence;
        node->bound = id.seq_ldefn().bound();
        node->element = from_identifier(*id.seq_ldefn().element_identifier());
        return node;
      case types::TI_PLAIN_ARRAY_SMALL:
        node->kind = Kind::kArray;
        for (auto b : id.array_sdefn().array_bound_seq()) node->dims.push_back(b);
        node->element = from_identifier(*id.array_sdefn().element_identifier());
        return node;
      case types::TI_PLAIN_ARRAY_LARGE:
        node->kind = Kind::kArray;
        node->dims.assign(id.array_ldefn().array_bound_seq().begin(), id.array_ldefn().array_bound_seq().end());
        node->element = from_identifier(*id.array_ldefn().element_identifier());
        return node;
      case types::EK_COMPLETE: {
        const std::string hash = id.equivalence_hash_to_string();
        if (auto it = done_.find(hash); it != done_.end()) return it->second;
        const types::TypeObject* object = types::TypeObjectFactory::get_instance()->get_type_object(&id);
        if (object == nullptr) {
          throw std::runtime_error("the TypeObject of a nested type (hash " + hash + ") is not known");
        }
        // fastddsgen 2.3's TypeObjects name a type without its modules ("Header"); the name it
        // was registered under is the qualified one.
        auto built = from_object(*object, types::TypeObjectFactory::get_instance()->get_type_name(&id));
        done_[hash] = built;
        return built;
      }
      case types::EK_MINIMAL:
        throw std::runtime_error("only a minimal TypeObject is known (member names are missing)");
      default:
        throw std::runtime_error("unsupported type identifier kind " + std::to_string(id._d()));
    }
  }

  // `qualified`: the type's fully qualified name when known, which replaces the TypeObject's.
  NodePtr from_object(const types::TypeObject& object, const std::string& qualified = "") {
    if (object._d() != types::EK_COMPLETE) {
      throw std::runtime_error("not a complete TypeObject (member names are missing)");
    }
    const auto& c = object.complete();
    auto node = std::make_shared<Node>();
    switch (c._d()) {
      case types::TK_STRUCTURE: {
        const auto& s = c.struct_type();
        if (s.struct_flags().IS_MUTABLE()) {
          throw std::runtime_error("mutable struct " + s.header().detail().type_name() +
                                   " (parameter-list CDR) is not supported");
        }
        node->kind = Kind::kStruct;
        node->name = qualified.find("::") != std::string::npos ? qualified : s.header().detail().type_name();
        if (s.header().base_type()._d() != types::TK_NONE) node->base = from_identifier(s.header().base_type());
        for (const auto& m : s.member_seq()) {
          node->members.push_back(
              {m.detail().name(), from_identifier(m.common().member_type_id()), m.common().member_flags().IS_KEY()});
        }
        return node;
      }
      case types::TK_ENUM: {
        const auto& e = c.enumerated_type();
        node->kind = Kind::kEnum;
        node->name = qualified.find("::") != std::string::npos ? qualified : e.header().detail().type_name();
        if (e.header().common().bit_bound() > 32) throw std::runtime_error("enum wider than 32 bits");
        for (const auto& l : e.literal_seq()) node->literals.emplace_back(l.detail().name(), l.common().value());
        return node;
      }
      case types::TK_ALIAS:
        return from_identifier(c.alias_type().body().common().related_type());
      case types::TK_ARRAY: {
        node->kind = Kind::kArray;
        const auto& a = c.array_type();
        node->dims.assign(a.header().common().bound_seq().begin(), a.header().common().bound_seq().end());
        node->element = from_identifier(a.element().common().type());
        return node;
      }
      case types::TK_SEQUENCE: {
        node->kind = Kind::kSequence;
        const auto& q = c.sequence_type();
        node->bound = q.header().common().bound();
        node->element = from_identifier(q.element().common().type());
        return node;
      }
      default:
        throw std::runtime_error("unsupported type kind " + std::to_string(c._d()) +
                                 " (unions, bitsets, bitmasks and maps are not decoded)");
    }
  }

 private:
  std::map<std::string, NodePtr> done_;  // by equivalence hash: each nested type built once
};

// ---------------------------------------------------------------------------------------------
// IDL: every named type in its modules, each before its first use, the described type last.
std::vector<std::string> split_scope(const std::string& name) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto at = name.find("::", start);
    parts.push_back(name.substr(start, at - start));
    if (at == std::string::npos) break;
    start = at + 2;
  }
  if (!parts.empty() && parts.front().empty()) parts.erase(parts.begin());
  return parts;
}

void collect_named(const NodePtr& n, std::vector<NodePtr>& order, std::set<std::string>& seen) {
  if (!n) return;
  if (n->element) collect_named(n->element, order, seen);
  if (n->kind != Kind::kStruct && n->kind != Kind::kEnum) return;
  if (seen.count(n->name) != 0) return;
  seen.insert(n->name);
  if (n->base) collect_named(n->base, order, seen);
  for (const auto& m : n->members) collect_named(m.type, order, seen);
  order.push_back(n);
}

// Fully qualified without the leading "::" (Foxglove's parser does not accept it).
std::string scoped(const std::string& name) { return name; }

// The declaration of a member: "type name[dims]".
std::string declare(const NodePtr& t, const std::string& name) {
  switch (t->kind) {
    case Kind::kStruct:
    case Kind::kEnum:
      return scoped(t->name) + " " + name;
    case Kind::kString:
      return (t->bound > 0 ? "string<" + std::to_string(t->bound) + ">" : std::string("string")) + " " + name;
    case Kind::kSequence: {
      // A sequence's element must be a single type name: arrays inside sequences have no IDL
      // spelling without a typedef, which these descriptions do not need for fovea's types.
      const std::string element = declare(t->element, "");
      std::string out = "sequence<" + element.substr(0, element.size() - 1);
      if (t->bound > 0) out += ", " + std::to_string(t->bound);
      return out + "> " + name;
    }
    case Kind::kArray: {
      std::string dims;
      for (auto d : t->dims) dims += "[" + std::to_string(d) + "]";
      return declare(t->element, name + dims);
    }
    default:
      return std::string(idl_primitive(t->kind)) + " " + name;
  }
}

std::string write_idl(const NodePtr& root) {
  std::vector<NodePtr> order;
  std::set<std::string> seen;
  collect_named(root, order, seen);
  std::ostringstream out;
  for (const auto& n : order) {
    auto parts = split_scope(n->name);
    const std::string local = parts.back();
    parts.pop_back();
    std::string indent;
    for (const auto& p : parts) {
      out << indent << "module " << p << " {\n";
      indent += "  ";
    }
    if (n->kind == Kind::kEnum) {
      out << indent << "enum " << local << " {";
      for (std::size_t i = 0; i < n->literals.size(); ++i) {
        out << (i ? ", " : " ") << n->literals[i].first;
      }
      out << " };\n";
    } else {
      out << indent << "struct " << local;
      if (n->base) out << " : " << scoped(n->base->name);
      out << " {\n";
      for (const auto& m : n->members) {
        out << indent << "  " << (m.key ? "@key " : "") << declare(m.type, m.name) << ";\n";
      }
      out << indent << "};\n";
    }
    for (std::size_t i = parts.size(); i-- > 0;) {
      indent.resize(indent.size() - 2);
      out << indent << "};\n";
    }
  }
  return out.str();
}

// ---------------------------------------------------------------------------------------------
// XCDR1 decoding.

// Text of a char array or string for JSON: as it is when it is UTF-8, else each byte as the
// Latin-1 character of that code (JSON must be UTF-8; a sample may carry any bytes).
std::string text(const char* p, std::size_t n) {
  std::string s(p, n);
  bool utf8 = true;
  for (std::size_t i = 0; i < n && utf8;) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    if (len == 0 || i + len > n) utf8 = false;
    for (std::size_t k = 1; utf8 && k < len; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) >> 6) != 2) utf8 = false;
    }
    i += len;
  }
  if (utf8) return s;
  std::string out;
  for (unsigned char c : s) {
    if (c < 0x80) {
      out += static_cast<char>(c);
    } else {
      out += static_cast<char>(0xC0 | (c >> 6));
      out += static_cast<char>(0x80 | (c & 0x3F));
    }
  }
  return out;
}
class Cursor {
 public:
  Cursor(std::span<const std::uint8_t> body, bool little, const std::string& type)
      : body_(body), little_(little), type_(type) {}

  void align(std::size_t a) { pos_ = (pos_ + a - 1) / a * a; }
  const std::uint8_t* take(std::size_t n, const std::string& field) {
    if (pos_ + n > body_.size()) {
      throw std::runtime_error("sample of " + type_ + " ends inside field '" + field + "' (offset " +
                               std::to_string(pos_ + 4) + ", " + std::to_string(body_.size() + 4) +
                               " bytes in all)");
    }
    const std::uint8_t* p = body_.data() + pos_;
    pos_ += n;
    return p;
  }
  template <class T>
  T read(const std::string& field) {
    align(std::min<std::size_t>(sizeof(T), 8));
    const std::uint8_t* p = take(sizeof(T), field);
    std::uint8_t bytes[sizeof(T)];
    std::memcpy(bytes, p, sizeof(T));
    if (little_ != (std::endian::native == std::endian::little)) std::reverse(bytes, bytes + sizeof(T));
    T v;
    std::memcpy(&v, bytes, sizeof(T));
    return v;
  }
  bool little() const { return little_; }
  std::size_t pos() const { return pos_; }

 private:
  std::span<const std::uint8_t> body_;
  bool little_;
  const std::string& type_;
  std::size_t pos_ = 0;
};

double read_number(Cursor& c, Kind k, const std::string& field) {
  switch (k) {
    case Kind::kBool: case Kind::kOctet: case Kind::kChar: return c.read<std::uint8_t>(field);
    case Kind::kInt16: return c.read<std::int16_t>(field);
    case Kind::kUInt16: return c.read<std::uint16_t>(field);
    case Kind::kInt32: return c.read<std::int32_t>(field);
    case Kind::kUInt32: return c.read<std::uint32_t>(field);
    case Kind::kInt64: return static_cast<double>(c.read<std::int64_t>(field));
    case Kind::kUInt64: return static_cast<double>(c.read<std::uint64_t>(field));
    case Kind::kFloat32: return c.read<float>(field);
    case Kind::kFloat64: return c.read<double>(field);
    default: {
      c.align(8);
      c.take(16, field);
      return std::nan("");
    }
  }
}

nlohmann::json read_primitive(Cursor& c, Kind k, const std::string& field) {
  switch (k) {
    case Kind::kBool: return c.read<std::uint8_t>(field) != 0;
    case Kind::kChar: {
      const char ch = static_cast<char>(c.read<std::uint8_t>(field));
      return text(&ch, 1);
    }
    case Kind::kOctet: return c.read<std::uint8_t>(field);
    case Kind::kInt16: return c.read<std::int16_t>(field);
    case Kind::kUInt16: return c.read<std::uint16_t>(field);
    case Kind::kInt32: return c.read<std::int32_t>(field);
    case Kind::kUInt32: return c.read<std::uint32_t>(field);
    case Kind::kInt64: return c.read<std::int64_t>(field);
    case Kind::kUInt64: return c.read<std::uint64_t>(field);
    case Kind::kFloat32: {
      const float v = c.read<float>(field);
      return std::isfinite(v) ? nlohmann::json(static_cast<double>(v)) : nlohmann::json(nullptr);
    }
    case Kind::kFloat64: {
      const double v = c.read<double>(field);
      return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
    }
    default:
      read_number(c, k, field);
      return nullptr;  // long double: no portable JSON form
  }
}

// `count` primitives of kind k: a list, a string (chars), or a summary past `limit`.
nlohmann::json read_primitives(Cursor& c, Kind k, std::size_t count, std::size_t limit,
                               const std::string& field) {
  if (k == Kind::kChar) {
    const std::uint8_t* p = c.take(count, field);
    const auto* end = std::find(p, p + count, 0);
    return text(reinterpret_cast<const char*>(p), static_cast<std::size_t>(end - p));
  }
  if (count > limit) {
    double sum = 0;
    std::size_t finite = 0;
    for (std::size_t i = 0; i < count; ++i) {
      const double v = read_number(c, k, field);
      if (std::isfinite(v)) {
        sum += v;
        ++finite;
      }
    }
    nlohmann::json s = {{"size", count}};
    s["mean"] = finite > 0 ? nlohmann::json(sum / static_cast<double>(finite)) : nlohmann::json(nullptr);
    return s;
  }
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < count; ++i) out.push_back(read_primitive(c, k, field));
  return out;
}

nlohmann::json read_value(Cursor& c, const Node& t, std::size_t limit, const std::string& field);

nlohmann::json read_array(Cursor& c, const Node& t, std::size_t dim, std::size_t limit,
                          const std::string& field) {
  std::size_t count = 1;
  for (std::size_t d = dim; d < t.dims.size(); ++d) count *= t.dims[d];
  const Node& e = *t.element;
  // Primitive arrays (all dimensions at once when summarised or of chars: the last dimension).
  if (is_primitive(e.kind) && (dim + 1 == t.dims.size() || (count > limit && e.kind != Kind::kChar))) {
    return read_primitives(c, e.kind, count, limit, field);
  }
  nlohmann::json out = nlohmann::json::array();
  for (std::uint32_t i = 0; i < t.dims[dim]; ++i) {
    out.push_back(dim + 1 < t.dims.size() ? read_array(c, t, dim + 1, limit, field)
                                         : read_value(c, e, limit, field));
  }
  return out;
}

void read_members(Cursor& c, const Node& t, std::size_t limit, const std::string& prefix, nlohmann::json& out) {
  if (t.base) read_members(c, *t.base, limit, prefix, out);
  for (const auto& m : t.members) {
    const std::string field = prefix.empty() ? m.name : prefix + "." + m.name;
    out[m.name] = read_value(c, *m.type, limit, field);
  }
}

nlohmann::json read_value(Cursor& c, const Node& t, std::size_t limit, const std::string& field) {
  switch (t.kind) {
    case Kind::kStruct: {
      nlohmann::json out = nlohmann::json::object();
      read_members(c, t, limit, field, out);
      return out;
    }
    case Kind::kEnum: {
      const auto v = c.read<std::int32_t>(field);
      for (const auto& [name, value] : t.literals) {
        if (value == v) return name;
      }
      return v;
    }
    case Kind::kString: {
      const auto n = c.read<std::uint32_t>(field);
      if (t.bound > 0 && n > t.bound + 1) {
        throw std::runtime_error("string '" + field + "' of " + std::to_string(n) + " bytes exceeds its bound " +
                                 std::to_string(t.bound));
      }
      const std::uint8_t* p = c.take(n, field);
      return text(reinterpret_cast<const char*>(p), n > 0 ? n - 1 : 0);
    }
    case Kind::kSequence: {
      const auto n = c.read<std::uint32_t>(field);
      if (t.bound > 0 && n > t.bound) {
        throw std::runtime_error("sequence '" + field + "' of " + std::to_string(n) + " elements exceeds its bound " +
                                 std::to_string(t.bound));
      }
      if (is_primitive(t.element->kind)) {
        // A length that cannot fit what is left fails before reading element by element.
        c.align(primitive_align(t.element->kind));
        if (static_cast<double>(n) * static_cast<double>(primitive_size(t.element->kind)) > 1e9) {
          throw std::runtime_error("sequence '" + field + "' claims " + std::to_string(n) + " elements");
        }
        return read_primitives(c, t.element->kind, n, limit, field);
      }
      nlohmann::json out = nlohmann::json::array();
      for (std::uint32_t i = 0; i < n; ++i) out.push_back(read_value(c, *t.element, limit, field));
      return out;
    }
    case Kind::kArray:
      return read_array(c, t, 0, limit, field);
    default:
      return read_primitive(c, t.kind, field);
  }
}

// Big-endian re-encoding of key members (DDS-RTPS 9.6.3.8), with CDR alignment of the output.
class KeyWriter {
 public:
  void put(const std::uint8_t* p, std::size_t n, std::size_t align, bool swap) {
    while (out.size() % align != 0) out.push_back(0);
    const std::size_t at = out.size();
    out.insert(out.end(), p, p + n);
    if (swap) std::reverse(out.begin() + static_cast<std::ptrdiff_t>(at), out.end());
  }
  std::vector<std::uint8_t> out;
};

// Reads one value of t; with a writer, also writes it big-endian.
void copy_value(Cursor& c, const Node& t, KeyWriter* w) {
  const bool swap = c.little();
  auto primitive = [&](Kind k) {
    const std::size_t size = primitive_size(k);
    c.align(primitive_align(k));
    const std::uint8_t* p = c.take(size, "key");
    if (w != nullptr) w->put(p, size, primitive_align(k), swap && size > 1);
  };
  switch (t.kind) {
    case Kind::kStruct:
      if (t.base) copy_value(c, *t.base, w);
      for (const auto& m : t.members) copy_value(c, *m.type, w);
      return;
    case Kind::kEnum: primitive(Kind::kUInt32); return;
    case Kind::kString: case Kind::kSequence: {
      c.align(4);
      const std::uint8_t* p = c.take(4, "key");
      std::uint32_t n;
      std::memcpy(&n, p, 4);
      if (swap != (std::endian::native != std::endian::little)) n = __builtin_bswap32(n);
      if (w != nullptr) w->put(p, 4, 4, swap);
      if (t.kind == Kind::kString) {
        const std::uint8_t* s = c.take(n, "key");
        if (w != nullptr) w->put(s, n, 1, false);
      } else {
        for (std::uint32_t i = 0; i < n; ++i) copy_value(c, *t.element, w);
      }
      return;
    }
    case Kind::kArray: {
      std::size_t count = 1;
      for (auto d : t.dims) count *= d;
      for (std::size_t i = 0; i < count; ++i) copy_value(c, *t.element, w);
      return;
    }
    default: primitive(t.kind); return;
  }
}

void copy_keys(Cursor& c, const Node& t, KeyWriter& w) {
  if (t.base) copy_keys(c, *t.base, w);
  for (const auto& m : t.members) copy_value(c, *m.type, m.key ? &w : nullptr);
}

// Largest XCDR1 size of a value starting at offset `at`; false when unbounded.
bool max_size(const Node& t, std::size_t& at) {
  auto align = [&](std::size_t a) { at = (at + a - 1) / a * a; };
  switch (t.kind) {
    case Kind::kStruct:
      if (t.base && !max_size(*t.base, at)) return false;
      for (const auto& m : t.members) {
        if (!max_size(*m.type, at)) return false;
      }
      return true;
    case Kind::kEnum: align(4); at += 4; return true;
    case Kind::kString:
      if (t.bound == 0) return false;
      align(4);
      at += 4 + t.bound + 1;
      return true;
    case Kind::kSequence:
      if (t.bound == 0) return false;
      align(4);
      at += 4;
      for (std::uint32_t i = 0; i < t.bound; ++i) {
        if (!max_size(*t.element, at)) return false;
      }
      return true;
    case Kind::kArray: {
      std::size_t count = 1;
      for (auto d : t.dims) count *= d;
      if (is_primitive(t.element->kind)) {
        align(primitive_align(t.element->kind));
        at += count * primitive_size(t.element->kind);
        return true;
      }
      for (std::size_t i = 0; i < count; ++i) {
        if (!max_size(*t.element, at)) return false;
      }
      return true;
    }
    default:
      align(primitive_align(t.kind));
      at += primitive_size(t.kind);
      return true;
  }
}

bool has_key(const Node& t) {
  if (t.base && has_key(*t.base)) return true;
  return std::any_of(t.members.begin(), t.members.end(), [](const Member& m) { return m.key; });
}

// ---------------------------------------------------------------------------------------------
class Description final : public TypeDescription {
 public:
  Description(std::string name, NodePtr root) : name_(std::move(name)), root_(std::move(root)) {
    std::size_t at = 0;
    // Fast DDS sizes a type's payload as its largest body, padded to 4, plus the 4-byte header.
    if (max_size(*root_, at)) max_bytes_ = static_cast<std::uint32_t>((at + 3) / 4 * 4 + 4);
    keyed_ = has_key(*root_);
  }
  const std::string& name() const override { return name_; }
  std::string idl() const override { return write_idl(root_); }
  nlohmann::json to_json(std::span<const std::uint8_t> cdr, std::size_t summarise_over) const override {
    Cursor c = body(cdr);
    return read_value(c, *root_, summarise_over, "");
  }
  Cursor body(std::span<const std::uint8_t> cdr) const {
    if (cdr.size() < 4) {
      throw std::runtime_error("sample of " + name_ + " has " + std::to_string(cdr.size()) +
                               " bytes, fewer than the 4-byte encapsulation header");
    }
    const int representation = cdr[0] << 8 | cdr[1];
    if (representation != 0 && representation != 1) {
      throw std::runtime_error("sample of " + name_ + " has encapsulation 0x" +
                               (std::ostringstream() << std::hex << representation).str() +
                               "; only plain CDR (XCDR1: 0x0000 big endian, 0x0001 little endian) is decoded");
    }
    return Cursor(cdr.subspan(4), representation == 1, name_);
  }
  const NodePtr& root() const { return root_; }
  std::uint32_t max_bytes() const { return max_bytes_; }
  bool keyed() const { return keyed_; }

 private:
  std::string name_;
  NodePtr root_;
  std::uint32_t max_bytes_ = 0;
  bool keyed_ = false;
};

std::shared_ptr<const TypeDescription> describe_object(const std::string& name, const types::TypeObject& object) {
  Builder builder;
  return std::make_shared<Description>(name, builder.from_object(object, name));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
std::string component_from_user_data(const std::vector<eprosima::fastrtps::rtps::octet>& data) {
  const std::string prefix = "fovea.component=";
  const std::string text(data.begin(), data.end());
  if (text.rfind(prefix, 0) != 0) return "";
  return text.substr(prefix.size());
}

std::vector<eprosima::fastrtps::rtps::octet> component_user_data(const std::string& component) {
  const std::string text = "fovea.component=" + component;
  return {text.begin(), text.end()};
}

std::shared_ptr<const TypeDescription> describe_announced(const std::string& type_name,
                                                          const types::TypeInformation* information,
                                                          const types::TypeObject* object) {
  auto* factory = types::TypeObjectFactory::get_instance();
  try {
    if (object != nullptr && object->_d() == types::EK_COMPLETE) {
      return describe_object(type_name, *object);
    }
    if (information != nullptr) {
      const auto& id = information->complete().typeid_with_size().type_id();
      if (id._d() == types::EK_COMPLETE) {
        if (const auto* known = factory->get_type_object(&id)) return describe_object(type_name, *known);
      }
    }
  } catch (const std::exception&) {
    // A type whose nested types this process does not know yet: no description (topics shows
    // the name only).
  }
  return nullptr;
}

std::uint32_t max_serialized_size(const TypeDescription& description) {
  const auto* d = dynamic_cast<const Description*>(&description);
  return d != nullptr ? d->max_bytes() : 0;
}

std::vector<std::uint8_t> key_bytes(const TypeDescription& description, std::span<const std::uint8_t> cdr) {
  const auto* d = dynamic_cast<const Description*>(&description);
  if (d == nullptr || !d->keyed()) return {};
  try {
    Cursor c = d->body(cdr);
    KeyWriter w;
    copy_keys(c, *d->root(), w);
    return w.out;
  } catch (const std::exception&) {
    return {};
  }
}

void md5(const std::vector<std::uint8_t>& bytes, eprosima::fastrtps::rtps::octet* digest) {
  ::MD5 hash;
  hash.update(reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<unsigned>(bytes.size()));
  hash.finalize();
  std::memcpy(digest, hash.digest, 16);
}

}  // namespace detail

std::shared_ptr<const TypeDescription> describe_fovea_type(const std::string& type_name) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const TypeDescription>> cache;
  std::lock_guard lock(mutex);
  if (auto it = cache.find(type_name); it != cache.end()) return it->second;
  // make_type_support registers fovea's TypeObjects with the factory.
  if (!msg::make_type_support(type_name)) return nullptr;
  const types::TypeObject* object = types::TypeObjectFactory::get_instance()->get_type_object(type_name, true);
  if (object == nullptr) return nullptr;
  std::shared_ptr<const TypeDescription> d;
  try {
    d = detail::describe_object(type_name, *object);
  } catch (const std::exception&) {
    return nullptr;
  }
  cache.emplace(type_name, d);
  return d;
}

}  // namespace fovea::observe
