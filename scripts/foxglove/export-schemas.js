// Writes Foxglove's own JSON Schemas of the 3D messages shellflip logs
// (foxglove.FrameTransforms, foxglove.SceneUpdate) from the pinned npm package
// @foxglove/schemas into src/log/foxglove-schemas/, which the Rust writer embeds.
// With --check it writes nothing and exits 1 when a file differs from the package.
"use strict";
const fs = require("fs");
const path = require("path");
const schemas = require("@foxglove/schemas/jsonschema");

const OUT = path.join(__dirname, "..", "..", "src", "log", "foxglove-schemas");
const NAMES = ["FrameTransforms", "SceneUpdate"];

const check = process.argv.includes("--check");
let differ = 0;
for (const name of NAMES) {
  const text = JSON.stringify(schemas[name], null, 2) + "\n";
  const file = path.join(OUT, `${name}.json`);
  if (check) {
    const have = fs.existsSync(file) ? fs.readFileSync(file, "utf8") : "";
    if (have !== text) {
      console.error(`error: ${file} differs from @foxglove/schemas' ${name}`);
      differ += 1;
    }
  } else {
    fs.mkdirSync(OUT, { recursive: true });
    fs.writeFileSync(file, text);
    console.log(`wrote ${file}`);
  }
}
process.exit(differ > 0 ? 1 : 0);
