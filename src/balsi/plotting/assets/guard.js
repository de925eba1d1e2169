// Counts script errors and blocked requests into data attributes of <html>, so that a
// headless check can tell a clean page from a broken one.
(function () {
  var r = document.documentElement;
  r.dataset.balsiErrors = "0"; r.dataset.balsiBlocked = "0";
  function bump(k) { r.dataset[k] = String(Number(r.dataset[k]) + 1); }
  window.addEventListener("error", function () { bump("balsiErrors"); }, true);
  window.addEventListener("unhandledrejection", function () { bump("balsiErrors"); });
  document.addEventListener("securitypolicyviolation", function () { bump("balsiBlocked"); });
  var e = console.error;
  console.error = function () { bump("balsiErrors"); return e.apply(console, arguments); };
})();
