// MathJax 3 for the maths of the pages (pymdownx.arithmatex wraps it in \( \) and \[ \])
// and of the walkthrough notebook's Markdown cells and LaTeX outputs ($ and $$). MathJax
// skips code and pre elements, so a dollar sign in code stays text. It is bundled beside
// this file, in mathjax/ (MathJax 3.2.2's es5/tex-mml-chtml.js, the woff-v2 fonts it loads
// from output/chtml/fonts/ and its Apache-2.0 LICENSE, from the django-static-mathjax
// 3.2.2.1 wheel on PyPI), so the pages need no network.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true,
  },
};

document$.subscribe(() => {
  MathJax.typesetPromise();
});
