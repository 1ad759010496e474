// Validate one glTF/GLB with the Khronos reference validator and print its JSON report.
// Usage: node validate.mjs FILE   (GAITWALK_NODE_MODULES: the folder holding gltf-validator)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { join } from "node:path";

const require = createRequire(join(process.env.GAITWALK_NODE_MODULES, "noop.js"));
const validator = require("gltf-validator");

const bytes = new Uint8Array(readFileSync(process.argv[2]));
// External resources are refused: the files we validate must be self-contained.
const report = await validator.validateBytes(bytes, {
  maxIssues: 0,
  externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri} refused`)),
});
process.stdout.write(JSON.stringify(report));
