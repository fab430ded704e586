// lightgap index: click a column header to sort the table (numbers numerically, empty cells last).
(function () {
  "use strict";
  var table = document.getElementById("scenes");
  if (!table) return;
  var heads = table.tHead.rows[0].cells;
  function key(row, col) {
    var cell = row.cells[col];
    if (!cell) return null;
    var v = cell.getAttribute("data-sort");
    return v === null ? cell.textContent.trim() : v;
  }
  function sortBy(col, type, dir) {
    var body = table.tBodies[0], rows = [].slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a, col), y = key(b, col);
      if (type === "num") {
        var fx = x === "" || x === null ? NaN : parseFloat(x), fy = y === "" || y === null ? NaN : parseFloat(y);
        if (isNaN(fx) && isNaN(fy)) return 0;
        if (isNaN(fx)) return 1;
        if (isNaN(fy)) return -1;
        return dir * (fx - fy);
      }
      return dir * String(x).localeCompare(String(y));
    });
    rows.forEach(function (r) { body.appendChild(r); });
  }
  [].forEach.call(heads, function (th, col) {
    var type = th.getAttribute("data-type");
    if (type === "none") return;
    th.addEventListener("click", function () {
      var dir = th.classList.contains("sorted-asc") ? -1 : 1;
      [].forEach.call(heads, function (h) { h.classList.remove("sorted-asc", "sorted-desc"); });
      th.classList.add(dir === 1 ? "sorted-asc" : "sorted-desc");
      sortBy(col, type, dir);
    });
  });
})();
