// MathJax 3 for the maths of the pages (pymdownx.arithmatex wraps it in \( \) and \[ \])
// and of the walkthrough notebook's Markdown cells and LaTeX outputs ($ and $$). MathJax
// skips code and pre elements, so a dollar sign in code stays text.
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
