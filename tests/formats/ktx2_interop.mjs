// Reads KTX2 files with ktx-parse (an independent KTX 2.0 implementation, npm) and prints, per
// file, what it found as JSON, and whether writing back what it read gives the same bytes.
// Used by tests/formats/test_ktx2_interop.py: KTX_PARSE=/path/to/ktx-parse/dist/index.mjs node
// ktx2_interop.mjs FILE... (an ES module is imported by its path: NODE_PATH does not apply).
import fs from 'fs';
import { pathToFileURL } from 'url';

const { read, write } = await import(pathToFileURL(process.env.KTX_PARSE).href);

const out = [];
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const container = read(bytes);
  const dfd = container.dataFormatDescriptor[0];
  const again = write(container, { keepWriter: true });
  out.push({
    file,
    vkFormat: container.vkFormat,
    typeSize: container.typeSize,
    width: container.pixelWidth,
    height: container.pixelHeight,
    levels: container.levels.length,
    levelBytes: container.levels[0].levelData.length,
    colorModel: dfd.colorModel,
    colorPrimaries: dfd.colorPrimaries,
    transferFunction: dfd.transferFunction,
    sampleUpper: dfd.samples.map((s) => s.sampleUpper),
    keys: Object.keys(container.keyValue),
    rewriteIdentical: Buffer.compare(Buffer.from(again), Buffer.from(bytes)) === 0,
  });
}
console.log(JSON.stringify(out));
