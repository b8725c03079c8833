// Runs first, in the page's head: every later error, even a syntax error in the viewer,
// is kept in window.__reportErrors and, as JSON, in the hidden element #report-errors
// (so a headless --dump-dom shows them).
window.__reportErrors = [];
window.__recordError = function (msg) {
  window.__reportErrors.push(String(msg));
  var el = document.getElementById("report-errors");
  if (el) { el.textContent = JSON.stringify(window.__reportErrors); }
};
window.addEventListener("error", function (e) {
  window.__recordError((e.message || "error") + (e.lineno ? " (line " + e.lineno + ")" : ""));
});
window.addEventListener("unhandledrejection", function (e) {
  window.__recordError("unhandled rejection: " + (e.reason && e.reason.message || e.reason));
});
