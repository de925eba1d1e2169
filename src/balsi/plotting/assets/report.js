// Click a column header of a table.sortable to sort its rows (numbers as numbers; again: reverse).
"use strict";
document.querySelectorAll("table.sortable").forEach(function (table) {
  var heads = table.querySelectorAll("thead th");
  heads.forEach(function (th, col) {
    th.classList.add("sort");
    th.addEventListener("click", function () {
      var asc = !th.classList.contains("asc");
      heads.forEach(function (h) { h.classList.remove("asc", "desc"); });
      th.classList.add(asc ? "asc" : "desc");
      var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
      function key(r) { var s = r.cells[col].dataset.v !== undefined ? r.cells[col].dataset.v : r.cells[col].textContent; var n = parseFloat(s); return isNaN(n) ? s : n; }
      rows.sort(function (a, b) {
        var x = key(a), y = key(b);
        if (typeof x === "number" && typeof y !== "number") return -1;
        if (typeof y === "number" && typeof x !== "number") return 1;
        return (x < y ? -1 : x > y ? 1 : 0) * (asc ? 1 : -1);
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
