// vtolbook: additions to sphinx-book-theme (loaded deferred, after MathJax).
//
// ipywidgets' embed manager (which shows the slider panels) typesets widget labels with the
// MathJax 2 call MathJax.Hub.Queue(["Typeset", MathJax.Hub, element]); the page loads MathJax 4,
// which has no Hub, so every slider would throw a TypeError. Give MathJax that one call.
(function () {
  const mj = window.MathJax;
  if (!mj || mj.Hub) return;
  mj.Hub = {
    Queue: function (job) {
      const element = Array.isArray(job) ? job[2] : null;
      if (element && typeof window.MathJax.typesetPromise === "function") {
        window.MathJax.typesetPromise([element]).catch(function () {});
      }
    },
  };
})();
