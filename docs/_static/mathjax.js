// MathJax for pymdownx.arithmatex (generic mode): \( \) inline, \[ \] display. The bundle is
// vendored under _static/mathjax/ (see VENDORED.txt there), so the site renders math offline.
window.MathJax = {
  tex: {inlineMath: [["\\(", "\\)"]], displayMath: [["\\[", "\\]"]], processEscapes: true, processEnvironments: true},
  options: {ignoreHtmlClass: ".*|", processHtmlClass: "arithmatex"},
};
// MathJax's startup typesets the page it is loaded on. document$ (mkdocs-material) emits once
// for that page and again for every page its instant navigation swaps in without a reload:
// typeset only those. (Clearing and re-typesetting the first page while MathJax's own startup
// typeset runs leaves the glyphs without their fonts: the equations show as blank space.)
let firstPage = true;
document$.subscribe(() => {
  if (firstPage) {
    firstPage = false;
    return;
  }
  MathJax.startup.promise.then(() => {
    MathJax.startup.output.clearCache();
    MathJax.typesetClear();
    MathJax.texReset();
    return MathJax.typesetPromise();
  });
});
