// MathJax 3 for the maths of the pages (pymdownx.arithmatex wraps it in \( \) and \[ \])
// and of the walkthrough notebook's Markdown and LaTeX outputs ($ and $$). Elsewhere a
// dollar sign is text: only those elements are processed.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex|jp-RenderedMarkdown|jp-RenderedLatex",
  },
};

document$.subscribe(() => {
  MathJax.typesetPromise();
});
