// Click a column header of a table.sortable to sort its rows (numbers as numbers; again: reverse).
// "report.html#sort=COLUMN" (or "#sort=-COLUMN", descending) opens with the runs sorted so.
"use strict";
document.querySelectorAll("table.sortable").forEach(function (table) {
  var heads = table.querySelectorAll("thead th");
  function key(row, col) {
    var cell = row.cells[col], s = cell.dataset.v !== undefined ? cell.dataset.v : cell.textContent, n = parseFloat(s);
    return isNaN(n) ? s : n;
  }
  function sortBy(th, col, asc) {
    heads.forEach(function (h) { h.classList.remove("asc", "desc"); });
    th.classList.add(asc ? "asc" : "desc");
    var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a, col), y = key(b, col);
      if (typeof x === "number" && typeof y !== "number") return -1;  // numbers first, then text ("–")
      if (typeof y === "number" && typeof x !== "number") return 1;
      return (x < y ? -1 : x > y ? 1 : 0) * (asc ? 1 : -1);
    });
    rows.forEach(function (r) { body.appendChild(r); });
  }
  heads.forEach(function (th, col) {
    th.classList.add("sort");
    th.addEventListener("click", function () { sortBy(th, col, !th.classList.contains("asc")); });
  });
  var m = /sort=(-?)([^&]+)/.exec(window.location.hash);
  if (m) heads.forEach(function (th, col) { if (th.textContent === decodeURIComponent(m[2])) sortBy(th, col, m[1] !== "-"); });
});
