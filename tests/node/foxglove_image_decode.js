// Decodes fovea's Foxglove image samples the way Foxglove does: @foxglove/omgidl-parser reads the
// schema text fovea advertises, @foxglove/omgidl-serialization's MessageReader decodes the CDR.
// Also checks that the schema declares the same fields, types and order as the definition
// Foxglove publishes in @foxglove/schemas. Prints one JSON object on stdout.
//
//   node foxglove_image_decode.js SCHEMA_NAME SCHEMA_FILE CDR_FILE [DATA_OUT_FILE]
//
// DATA_OUT_FILE receives the decoded `data` bytes (pixels or JPEG) for the C++ side to compare.
"use strict";
const fs = require("fs");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");
const { foxgloveMessageSchemas } = require("@foxglove/schemas/internal");
const { generateOmgIdl } = require("@foxglove/schemas/dist/internal/generateOmgIdl.js");

// Foxglove's own IDL for a type, made self-contained (its #include of Time.idl replaced by the
// text of Time.idl).
function foxgloveIdl(typeName) {
  const strip = (text) => text.replace(/^#include .*$/gm, "");
  return strip(generateOmgIdl(foxgloveMessageSchemas.Timestamp)) +
         strip(generateOmgIdl(foxgloveMessageSchemas[typeName]));
}

function shape(definitions, name) {
  const def = definitions.find((d) => d.name === name);
  if (!def) return null;
  return def.definitions.map((f) => ({
    name: f.name, type: f.type, isArray: !!f.isArray, isComplex: !!f.isComplex,
    arrayLengths: f.arrayLengths ?? null, arrayUpperBound: f.arrayUpperBound ?? null,
  }));
}

function main() {
  const [schemaName, schemaFile, cdrFile, dataOut] = process.argv.slice(2);
  const schema = fs.readFileSync(schemaFile, "utf8");
  const ours = parseIDL(schema);
  const typeName = schemaName.replace(/^foxglove::/, "");
  const theirs = parseIDL(foxgloveIdl(typeName));
  const sameFields = ["foxglove::Time", schemaName].every(
      (n) => JSON.stringify(shape(ours, n)) === JSON.stringify(shape(theirs, n)) &&
             shape(ours, n) !== null);
  const reader = new MessageReader(schemaName, ours);
  const bytes = fs.readFileSync(cdrFile);
  const msg = reader.readMessage(new Uint8Array(bytes.buffer, bytes.byteOffset, bytes.byteLength));
  const data = msg.data;
  let sum = 0;
  for (let i = 0; i < data.length; ++i) sum += data[i];
  if (dataOut) fs.writeFileSync(dataOut, Buffer.from(data.buffer, data.byteOffset, data.length));
  const { data: _ignored, ...fields } = msg;
  process.stdout.write(JSON.stringify({
    sameFieldsAsFoxglove: sameFields, fields, dataLength: data.length, dataSum: sum,
  }) + "\n");
}

try {
  main();
} catch (e) {
  process.stdout.write(JSON.stringify({ fatal: String(e && e.message ? e.message : e) }) + "\n");
  process.exit(1);
}
