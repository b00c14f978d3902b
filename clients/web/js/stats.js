// The stats table under the quality panel: what the frame on screen modelled and cost, from
// the X-Penumbra-* headers of its answer (the daemon lists them in Access-Control-Expose-Headers).

export const STATS = [
  ['X-Penumbra-Slices', 'slices'],
  ['X-Penumbra-Light-Resolution', 'light buffer'],
  ['X-Penumbra-Light-Pass', 'light pass'],
  ['X-Penumbra-Phase-Path', 'phase path'],
  ['X-Penumbra-Precision', 'precision'],
  ['X-Penumbra-Preintegrated', 'pre-integration'],
  ['X-Penumbra-Space-Skipping', 'space skipping'],
  ['X-Penumbra-Surfaces', 'hard surfaces'],
  ['X-Penumbra-Light-Events', 'light events'],
  ['X-Penumbra-Thin-Light', 'thin light'],
  ['X-Penumbra-Chromatic', 'chromatic'],
  ['X-Penumbra-Surface-Term', 'surface term'],
  ['X-Penumbra-Volume-Tiles', 'volume tiles'],
  ['X-Penumbra-Volume-Copy', 'volume copy'],
  ['X-Penumbra-Label-Slots', 'label slots'],
  ['X-Penumbra-Multiple-Scattering', 'multiple scattering'],
  ['X-Penumbra-Multiple-Scattering-Reason', 'multiple scattering, why'],
  ['X-Penumbra-Multiple-Ms', 'diffusion solve ms'],
  ['X-Penumbra-Model-Error', 'model error (vs path tracer)'],
  ['X-Penumbra-Lights', 'lights'],
  ['X-Penumbra-Light-Slices', 'slices per light'],
  ['X-Penumbra-Light-Grid', 'point-light grid'],
  ['X-Penumbra-Predicted-Error', 'predicted error'],
  ['X-Penumbra-Early-Termination', 'early termination'],
  ['X-Penumbra-Chunks', 'chunks'],
  ['X-Penumbra-Estimate-Ms', 'estimate ms'],
  ['X-Penumbra-Estimate-Copy-Ms', 'estimate on the low-res copy ms'],
  ['X-Penumbra-Render-Ms', 'render ms'],
  ['X-Penumbra-Encode-Ms', 'encode ms'],
  ['X-Penumbra-Queue-Ms', 'queue ms'],
  ['X-Penumbra-Upload-Ms', 'volume upload ms'],
  ['X-Penumbra-Cache', 'frame cache'],
];

// Fills `table` with one row per header the answer carries (row.dataset.header names it).
export function showStats(table, headers, wish) {
  table.replaceChildren();
  const caption = table.createCaption();
  caption.textContent = `The frame on screen (${wish.kind === 'preview' ? 'preview' : 'full'}, ` +
    `${wish.scene.image.width}×${wish.scene.image.height}, ${wish.scene.image.format})`;
  for (const [header, label] of STATS) {
    let value = headers.get(header);
    if (value === null) continue;
    // Only a full volume's first frame read from the store has a part made on its copy.
    if (header === 'X-Penumbra-Estimate-Copy-Ms' && Number(value) === 0) continue;
    if (header === 'X-Penumbra-Predicted-Error') {
      const target = wish.scene.quality.max_error;
      // An explicit plan too costly to estimate says so ("not_estimated"), not a number.
      value = (Number.isFinite(Number(value)) ? Number(value).toPrecision(3) : 'not estimated') +
        (target ? ` (target ${target})` : '');
    }
    const row = table.insertRow();
    row.dataset.header = header;
    row.insertCell().textContent = label;
    row.insertCell().textContent = value;
  }
}
