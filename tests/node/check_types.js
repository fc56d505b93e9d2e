// Checks fovea's type descriptions with Foxglove's own OMG IDL tools: for every
// <name>.idl / <name>.{le,be}.cdr / <name>.json in the folder given, the IDL parses with
// @foxglove/omgidl-parser and each sample decodes with @foxglove/omgidl-serialization's
// MessageReader to the values fovea's to_json() gave (written unsummarised).
// Usage: node check_types.js DIR   Exit 0 and "ok: N types" when all agree.
"use strict";
const fs = require("fs");
const path = require("path");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");

const utf8 = new TextDecoder("utf-8", { fatal: true });

// Text of char bytes as fovea writes it: UTF-8 when the bytes are, else Latin-1.
function text(bytes) {
  try {
    return utf8.decode(bytes);
  } catch (e) {
    return bytes.toString("latin1");
  }
}

// Foxglove's values in the form of fovea's JSON: typed arrays as lists, 64-bit integers as
// numbers, NaN and infinities as null, char arrays (uint8 in Foxglove's reading) as strings cut
// at the first NUL where fovea's value is a string, and where fovea summarised an array
// ({size, mean}) the same summary of Foxglove's values.
function normalise(value, expected) {
  if (typeof value === "bigint") return Number(value);
  if (typeof value === "number") return Number.isFinite(value) ? value : null;
  if (typeof value === "string" && typeof expected === "string") return value;
  if (ArrayBuffer.isView(value) || Array.isArray(value)) {
    const list = Array.from(value);
    if (typeof expected === "string") {
      const end = list.indexOf(0);
      return text(Buffer.from(end >= 0 ? list.slice(0, end) : list));
    }
    if (expected && !Array.isArray(expected) && typeof expected === "object" && "size" in expected) {
      let sum = 0;
      let finite = 0;
      for (const v of list) {
        const n = typeof v === "bigint" ? Number(v) : Number(v);
        if (Number.isFinite(n)) {
          sum += n;
          ++finite;
        }
      }
      return { size: list.length, mean: finite > 0 ? sum / finite : null };
    }
    return list.map((v, i) => normalise(v, Array.isArray(expected) ? expected[i] : undefined));
  }
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = normalise(v, expected ? expected[k] : undefined);
    return out;
  }
  return value;
}

function same(a, b, where, problems) {
  if (problems.length > 5) return;
  if (typeof a === "number" && typeof b === "number") {
    if (a !== b && Math.abs(a - b) > 1e-12 * Math.max(Math.abs(a), Math.abs(b))) {
      problems.push(`${where}: foxglove ${a}, fovea ${b}`);
    }
    return;
  }
  if (Array.isArray(a) && Array.isArray(b)) {
    if (a.length !== b.length) return problems.push(`${where}: foxglove ${a.length} elements, fovea ${b.length}`);
    a.forEach((v, i) => same(v, b[i], `${where}[${i}]`, problems));
    return;
  }
  if (a && b && typeof a === "object" && typeof b === "object") {
    const keys = new Set([...Object.keys(a), ...Object.keys(b)]);
    for (const k of keys) {
      if (!(k in a)) problems.push(`${where}.${k}: missing in foxglove's reading`);
      else if (!(k in b)) problems.push(`${where}.${k}: missing in fovea's`);
      else same(a[k], b[k], `${where}.${k}`, problems);
    }
    return;
  }
  if (a !== b) problems.push(`${where}: foxglove ${JSON.stringify(a)}, fovea ${JSON.stringify(b)}`);
}

const dir = process.argv[2];
if (!dir) {
  console.error("usage: node check_types.js DIR");
  process.exit(2);
}
let checked = 0;
let failed = false;
for (const file of fs.readdirSync(dir).filter((f) => f.endsWith(".idl")).sort()) {
  const name = file.slice(0, -4);
  const idl = fs.readFileSync(path.join(dir, file), "utf8");
  const expected = JSON.parse(fs.readFileSync(path.join(dir, name + ".json"), "utf8"));
  let definitions;
  try {
    definitions = parseIDL(idl);
  } catch (e) {
    console.error(`${name}: the IDL does not parse: ${String(e.message).split("\n")[0]}`);
    failed = true;
    continue;
  }
  const reader = new MessageReader(name, definitions);
  for (const endian of ["le", "be"]) {
    const cdr = fs.readFileSync(path.join(dir, `${name}.${endian}.cdr`));
    let decoded;
    try {
      decoded = reader.readMessage(cdr);
    } catch (e) {
      console.error(`${name} (${endian}): foxglove cannot decode the sample: ${e.message}`);
      failed = true;
      continue;
    }
    const problems = [];
    same(normalise(decoded, expected), expected, name, problems);
    if (problems.length > 0) {
      console.error(`${name} (${endian}): values differ:\n  ` + problems.join("\n  "));
      failed = true;
    }
  }
  ++checked;
}
if (checked === 0) {
  console.error(`no .idl file in ${dir}`);
  process.exit(1);
}
if (failed) process.exit(1);
console.log(`ok: ${checked} types`);
